/* Timer0 in CTC mode at 1 kHz: 16 MHz / 64 / 250. */
#include "clock.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

static volatile uint32_t millis;

ISR(TIMER0_COMPA_vect) { millis++; }

void clock_init(void)
{
	TCCR0A = _BV(WGM01);
	OCR0A = (uint8_t)(F_CPU / 64u / 1000u - 1u);
	TIMSK0 = _BV(OCIE0A);
	TCCR0B = _BV(CS01) | _BV(CS00);
}

uint32_t clock_millis(void)
{
	uint32_t now;
	ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { now = millis; }
	return now;
}
