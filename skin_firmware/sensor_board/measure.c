/*
 * Charge/discharge timing as the 2018 paper's boards do it, with Timer1's input capture so the
 * count does not depend on the loop's own instruction timing. Drive pin PD6 through R to the
 * sensor electrode, electrode to ICP1 (PB0). A count of n IC is n / 16 MHz of charge plus
 * discharge: t = R C (ln(Vcc / (Vcc - V_IH)) + ln(Vcc / V_IL)) (README: choosing R).
 */
#include "measure.h"

#include <avr/io.h>

#define DRIVE_BIT PD6
#define SENSE_BIT PB0

void measure_init(void)
{
	DDRD |= _BV(DRIVE_BIT);
	PORTD &= (uint8_t)~_BV(DRIVE_BIT);
	DDRB &= (uint8_t)~_BV(SENSE_BIT);
	PORTB &= (uint8_t)~_BV(SENSE_BIT); /* no pull-up: it would charge the sensor */
	TCCR1A = 0;
	TCCR1B = 0;
}

/* Cycles from now until ICP1 shows the edge (rising or falling), or 0xFFFF on overflow. */
static uint16_t edge(uint8_t rising)
{
	TCCR1B = 0;
	TCNT1 = 0;
	TIFR1 = _BV(ICF1) | _BV(TOV1);
	/* Noise canceller off (it adds 4 cycles); prescaler 1: one count per instruction cycle. */
	TCCR1B = (uint8_t)((rising ? _BV(ICES1) : 0) | _BV(CS10));
	if (rising)
		PORTD |= _BV(DRIVE_BIT);
	else
		PORTD &= (uint8_t)~_BV(DRIVE_BIT);
	while (!(TIFR1 & (_BV(ICF1) | _BV(TOV1))))
		;
	uint16_t cycles = (TIFR1 & _BV(ICF1)) ? ICR1 : 0xFFFFu;
	TCCR1B = 0;
	return cycles;
}

uint16_t measure_count(void)
{
	/* Start from an empty sensor: the previous discharge ended at V_IL, not 0 V. */
	PORTD &= (uint8_t)~_BV(DRIVE_BIT);
	for (uint16_t wait = 0xFFFF; (PINB & _BV(SENSE_BIT)) && wait; wait--)
		;
	uint16_t charge = edge(1);
	uint16_t discharge = edge(0);
	uint32_t total = (uint32_t)charge + discharge;
	return total >= COUNT_SATURATED ? COUNT_SATURATED : (uint16_t)total;
}
