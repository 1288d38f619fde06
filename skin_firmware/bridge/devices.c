/*
 * Register transfers and units of the skin's devices. The ASDX 030PG maps 0-30 psi gauge onto
 * 10-90 % of a 10-bit ADC on its supply; a set point byte is the ADC code >> 2 and stands for
 * the centre of its four codes, as skin_driver's i2c backend has it.
 */
#include "devices.h"

#include <math.h>

#include "../common/crc16.h"

#define ADC_FULL_SCALE 1023.0f
#define SENSOR_SPAN 206842.71f /* 30 psi, Pa */

static float pa_to_adc(float pressure)
{
	return ADC_FULL_SCALE * (0.1f + 0.8f * pressure / SENSOR_SPAN);
}

static float code_pa(uint8_t code)
{
	return ((4.0f * code + 1.5f) / ADC_FULL_SCALE - 0.1f) * SENSOR_SPAN / 0.8f;
}

uint8_t setpoint_ceiling(uint32_t max_pressure)
{
	float code = floorf((pa_to_adc((float)max_pressure) - 1.5f) / 4.0f);
	if (code < 0.0f)
		return 0;
	if (code > 255.0f)
		return 255;
	uint8_t ceiling = (uint8_t)code;
	/* Guard the floor against rounding at an exact boundary. */
	if (ceiling > 0 && code_pa(ceiling) > (float)max_pressure)
		ceiling--;
	return ceiling;
}

uint8_t setpoint_code(uint32_t pressure, uint8_t ceiling)
{
	float code = roundf((pa_to_adc((float)pressure) - 1.5f) / 4.0f);
	if (code < 0.0f)
		return 0;
	return code >= (float)ceiling ? ceiling : (uint8_t)code;
}

int32_t adc_to_pa(uint16_t adc)
{
	return (int32_t)lroundf(((float)adc / ADC_FULL_SCALE - 0.1f) * SENSOR_SPAN / 0.8f);
}

twi_status_t regulator_setpoint(uint8_t address, uint8_t code)
{
	const uint8_t bytes[] = {REG_SETPOINT_HIGH, code};
	return twi_transfer(address, bytes, sizeof bytes, 0, 0);
}

twi_status_t regulator_automatic(uint8_t address, uint8_t half_band)
{
	/* Indices 21 and 22 in one write: the array index advances. */
	const uint8_t bytes[] = {REG_HALF_BAND, half_band, MODE_AUTOMATIC};
	return twi_transfer(address, bytes, sizeof bytes, 0, 0);
}

twi_status_t regulator_vent(uint8_t address)
{
	/* 16 set point 0 (below atmosphere: it keeps releasing), 17 unused, 18 release. */
	const uint8_t setpoint[] = {REG_SETPOINT_HIGH, 0, 0, STATE_RELEASE};
	twi_status_t status = twi_transfer(address, setpoint, sizeof setpoint, 0, 0);
	const uint8_t manual[] = {REG_OPERATION_MODE, MODE_MANUAL};
	twi_status_t second = twi_transfer(address, manual, sizeof manual, 0, 0);
	return status != TWI_OK ? status : second;
}

twi_status_t regulator_pressure(uint8_t address, uint16_t *adc)
{
	const uint8_t index = REG_PRESSURE_HIGH;
	uint8_t bytes[2];
	twi_status_t status = twi_transfer(address, &index, 1, bytes, 2);
	if (status != TWI_OK)
		return status;
	/* The regulator's firmware leaves bits 5..0 zero: anything else is not its answer. */
	*adc = (bytes[1] & 0x3F) ? ADC_GARBAGE
				 : (uint16_t)(((uint16_t)bytes[0] << 2) | (bytes[1] >> 6));
	return TWI_OK;
}

twi_status_t sensor_count(uint8_t address, uint16_t *count)
{
	/* The board's registers from 0: count (high byte first), status, sequence, and a
	 * CRC-16/CCITT-FALSE of those four, high byte first (README, "The sensor board"). */
	const uint8_t index = 0;
	uint8_t bytes[6];
	twi_status_t status = twi_transfer(address, &index, 1, bytes, sizeof bytes);
	if (status != TWI_OK)
		return status;
	uint16_t check = (uint16_t)(((uint16_t)bytes[4] << 8) | bytes[5]);
	if (crc16(bytes, 4) != check || (bytes[2] & SENSOR_STATUS_RESERVED))
		*count = SENSOR_GARBAGE;
	else
		*count = (uint16_t)(((uint16_t)bytes[0] << 8) | bytes[1]);
	return TWI_OK;
}
