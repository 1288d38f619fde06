/*
 * A write sets the register index (first byte; later bytes are ignored: nothing is writable),
 * a read returns registers from the index on, then 0xFF; registers 3 and 4 check 0..2, so a
 * bridge tells a count from the garbage of a board whose clock or bus has gone wrong.
 * Without a write, a read starts at
 * REG_COUNT_HIGH, so a bare 2-byte read returns the count, high byte first, as skin_sim's model
 * and skin_driver's i2c backend have it.
 */
#include "twi_slave.h"

#include "../common/crc16.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/twi.h>

static volatile uint8_t registers[REGISTER_COUNT];
/* What the current read transfer serves: a copy, so a new count cannot tear a read. */
static volatile uint8_t snapshot[REGISTER_COUNT];
static volatile uint8_t index;
static volatile uint8_t first_byte;

#define ACK (_BV(TWEN) | _BV(TWIE) | _BV(TWINT) | _BV(TWEA))

void twi_slave_init(uint8_t address)
{
	TWAR = (uint8_t)(address << 1);
	TWCR = ACK;
}

void twi_slave_publish(uint16_t count, uint8_t status)
{
	ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
	{
		registers[REG_COUNT_HIGH] = (uint8_t)(count >> 8);
		registers[REG_COUNT_LOW] = (uint8_t)count;
		registers[REG_STATUS] = (uint8_t)(status | STATUS_FRESH);
		registers[REG_SEQUENCE]++;
	}
}

static uint8_t next(void)
{
	uint8_t value = index < REGISTER_COUNT ? snapshot[index] : 0xFFu;
	if (index == REG_COUNT_LOW)
		registers[REG_STATUS] &= (uint8_t)~STATUS_FRESH;
	if (index < 0xFF)
		index++;
	return value;
}

ISR(TWI_vect)
{
	switch (TW_STATUS) {
	case TW_SR_SLA_ACK:
		first_byte = 1;
		break;
	case TW_SR_DATA_ACK:
		if (first_byte)
			index = TWDR;
		first_byte = 0;
		break;
	case TW_ST_SLA_ACK: {
		for (uint8_t i = 0; i < REGISTER_COUNT; i++)
			snapshot[i] = registers[i];
		/* The check covers what this read serves, the fresh flag included. */
		uint8_t checked[REG_CHECK_HIGH] = {snapshot[0], snapshot[1], snapshot[2]};
		uint16_t check = crc16(checked, REG_CHECK_HIGH);
		snapshot[REG_CHECK_HIGH] = (uint8_t)(check >> 8);
		snapshot[REG_CHECK_LOW] = (uint8_t)check;
		TWDR = next();
		break;
	}
	case TW_ST_DATA_ACK:
		TWDR = next();
		break;
	case TW_SR_STOP:
		break;
	case TW_ST_DATA_NACK:
	case TW_ST_LAST_DATA:
		/* The master has what it wanted: the next bare read starts at the count again. */
		index = REG_COUNT_HIGH;
		break;
	default:
		/* A bus error: release the lines and listen again. */
		TWCR = _BV(TWEN) | _BV(TWINT) | _BV(TWSTO) | _BV(TWEA) | _BV(TWIE);
		return;
	}
	TWCR = ACK;
}
