/*
 * The ASDX 030PG maps 0-30 psi gauge onto 10-90 % of a 10-bit ADC on its supply; a set point
 * byte is the ADC code >> 2 and stands for the centre of its four codes (skin_driver's i2c
 * backend, docs/design.md §6). Fixed point instead of the AVR's software float: the four
 * conversions of a segment cost about 1.5 ms of a 10 ms cycle in float. Constants are
 * 30 psi = 206842.71880 Pa; the host tests check every pressure and code against the formula.
 */
#include "units.h"

/* code = round((1023 (0.1 + 0.8 p / span) - 1.5) / 4) = round(25.2 + p * 204.6 / span),
 * in units of 2^-24: 204.6 / span = (16595 + 20111 / 65536) 2^-24. */
#define CODE_PER_PA 16595ul
#define CODE_PER_PA_FRACTION 20111ul
#define CODE_OFFSET 422785843ul /* 25.2 * 2^24 */

/* Pa = adc * span / 818.4 - span / 8, in units of 2^-12: span / 818.4 = (1035224 + 36402 /
 * 65536) 2^-12 and span / 8 = 105903472 2^-12. */
#define PA_PER_CODE 1035224l
#define PA_PER_CODE_FRACTION 36402l
#define PA_OFFSET 105903472l

uint8_t setpoint_code(uint32_t pressure, uint8_t ceiling)
{
	if (pressure > SENSOR_SPAN_PA)
		pressure = SENSOR_SPAN_PA;
	uint32_t scaled = pressure * CODE_PER_PA + ((pressure * CODE_PER_PA_FRACTION) >> 16) +
			  CODE_OFFSET + (1ul << 23);
	uint32_t code = scaled >> 24;
	return code >= ceiling ? ceiling : (uint8_t)code;
}

int32_t adc_to_pa(uint16_t adc)
{
	int32_t scaled = (int32_t)adc * PA_PER_CODE + (((int32_t)adc * PA_PER_CODE_FRACTION) >> 16) -
			 PA_OFFSET;
	/* Round to nearest; an arithmetic shift floors negative values as well. */
	return (scaled + 2048) >> 12;
}

/* The pressure a set point byte stands for, Pa, in units of 2^-12 (adc = 4 code + 1.5). */
static int32_t code_pa_scaled(uint8_t code)
{
	int32_t twice_adc = 8l * code + 3l;
	return (twice_adc * PA_PER_CODE + ((twice_adc * PA_PER_CODE_FRACTION) >> 16)) / 2 - PA_OFFSET;
}

uint8_t setpoint_ceiling(uint32_t max_pressure)
{
	int32_t limit = (int32_t)(max_pressure > SENSOR_SPAN_PA ? SENSOR_SPAN_PA : max_pressure) << 12;
	uint8_t code = 255;
	while (code > 0 && code_pa_scaled(code) > limit)
		code--;
	return code;
}
