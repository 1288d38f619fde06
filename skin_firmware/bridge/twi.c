/*
 * The TWI state machine runs in its interrupt, as Arduino's Wire does: simavr 1.6 does not
 * clear TWINT for polled code. It also reports 0x28 instead of 0x18 after SLA+W, so both are
 * taken as "the last byte was acknowledged", which they mean on hardware too.
 */
#include "twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

#include "clock.h"

#if defined(__AVR_ATmega2560__)
#define TWI_PORT PORTD
#define TWI_DDR DDRD
#define TWI_PIN PIND
#define SDA_BIT 1
#define SCL_BIT 0
#else
#define TWI_PORT PORTC
#define TWI_DDR DDRC
#define TWI_PIN PINC
#define SDA_BIT 4
#define SCL_BIT 5
#endif

#define TWI_HZ 400000ul
#define TIMEOUT_MS 3u

#define RUN (_BV(TWEN) | _BV(TWIE) | _BV(TWINT))

static volatile uint8_t sla;
static volatile uint8_t wbuf[TWI_BUFFER];
static volatile uint8_t wlength;
static volatile uint8_t windex;
static volatile uint8_t *volatile rbuf;
static volatile uint8_t rlength;
static volatile uint8_t rindex;
static volatile uint8_t busy;
static volatile twi_status_t result;

static void enable(void)
{
	/* Internal pull-ups beside the board's 4.7 kOhm ones. */
	TWI_DDR &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
	TWI_PORT |= _BV(SDA_BIT) | _BV(SCL_BIT);
	TWSR = 0;
	TWBR = (uint8_t)((F_CPU / TWI_HZ - 16u) / 2u);
	TWCR = _BV(TWEN);
}

void twi_init(void) { enable(); }

static void finish(twi_status_t status)
{
	TWCR = _BV(TWEN) | _BV(TWINT) | _BV(TWSTO);
	result = status;
	busy = 0;
}

ISR(TWI_vect)
{
	switch (TW_STATUS) {
	case TW_START:
	case TW_REP_START:
		TWDR = sla;
		TWCR = RUN;
		break;
	case TW_MT_SLA_ACK:
	case TW_MT_DATA_ACK:
		if (windex < wlength) {
			TWDR = wbuf[windex++];
			TWCR = RUN;
		} else if (rlength) {
			sla |= 1u; /* SLA+R after a repeated start */
			TWCR = RUN | _BV(TWSTA);
		} else {
			finish(TWI_OK);
		}
		break;
	case TW_MT_SLA_NACK:
		finish(TWI_NACK_ADDRESS);
		break;
	case TW_MT_DATA_NACK:
		/* simavr's 0x30 after SLA+W (no data byte sent yet) is an address NACK. */
		finish(windex == 0 ? TWI_NACK_ADDRESS : TWI_NACK_DATA);
		break;
	case TW_MR_SLA_ACK:
		TWCR = rlength > 1 ? (uint8_t)(RUN | _BV(TWEA)) : (uint8_t)RUN;
		break;
	case TW_MR_SLA_NACK:
		finish(TWI_NACK_ADDRESS);
		break;
	case TW_MR_DATA_ACK:
		rbuf[rindex++] = TWDR;
		TWCR = rindex + 1u < rlength ? (uint8_t)(RUN | _BV(TWEA)) : (uint8_t)RUN;
		break;
	case TW_MR_DATA_NACK:
		rbuf[rindex++] = TWDR;
		finish(TWI_OK);
		break;
	default:
		/* Arbitration lost or a bus error: release the bus and report it. */
		TWCR = 0;
		result = TWI_TIMEOUT;
		busy = 0;
		break;
	}
}

static uint8_t lines_high(void)
{
	uint8_t mask = _BV(SDA_BIT) | _BV(SCL_BIT);
	return (TWI_PIN & mask) == mask;
}

twi_status_t twi_recover(void)
{
	TWCR = 0;
	TWI_PORT &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
	/* Open drain by hand: output low to pull a line down, input to let it go. */
	for (uint8_t pulse = 0; pulse < 9 && !(TWI_PIN & _BV(SDA_BIT)); pulse++) {
		TWI_DDR |= _BV(SCL_BIT);
		_delay_us(5);
		TWI_DDR &= (uint8_t)~_BV(SCL_BIT);
		_delay_us(5);
	}
	/* STOP: SDA rises while SCL is high. */
	TWI_DDR |= _BV(SDA_BIT);
	_delay_us(5);
	TWI_DDR &= (uint8_t)~_BV(SDA_BIT);
	_delay_us(5);
	enable();
	return lines_high() ? TWI_OK : TWI_BUS_STUCK;
}

twi_status_t twi_transfer(uint8_t address, const uint8_t *write, uint8_t wlen, uint8_t *read,
			  uint8_t rlen)
{
	if (wlen > TWI_BUFFER || rlen > TWI_BUFFER)
		return TWI_NACK_DATA;
	if (!lines_high() && twi_recover() != TWI_OK)
		return TWI_BUS_STUCK;
	for (uint8_t i = 0; i < wlen; i++)
		wbuf[i] = write[i];
	wlength = wlen;
	windex = 0;
	rbuf = read;
	rlength = rlen;
	rindex = 0;
	/* A read-only transfer addresses SLA+R at once. */
	sla = (uint8_t)((address << 1) | (wlen == 0 && rlen ? 1u : 0u));
	busy = 1;
	result = TWI_TIMEOUT;
	TWCR = RUN | _BV(TWSTA);
	uint32_t start = clock_millis();
	while (busy) {
		if (clock_millis() - start > TIMEOUT_MS) {
			TWCR = 0;
			busy = 0;
			enable();
			return TWI_TIMEOUT;
		}
	}
	/* The STOP leaves the bus within a bit time; do not start the next one over it. */
	while (TWCR & _BV(TWSTO)) {
		if (clock_millis() - start > TIMEOUT_MS)
			return TWI_TIMEOUT;
	}
	return result;
}
