/* The sensor board's I2C slave: a small register file read from an index (README). */
#ifndef SKIN_TWI_SLAVE_H
#define SKIN_TWI_SLAVE_H

#include <stdint.h>

/* Register indices. */
#define REG_COUNT_HIGH 0u
#define REG_COUNT_LOW 1u
#define REG_STATUS 2u
#define REG_CHECK_HIGH 3u /* CRC-16/CCITT-FALSE of registers 0..2, high byte first */
#define REG_CHECK_LOW 4u
#define REG_SEQUENCE 5u
#define REGISTER_COUNT 6u
#define STATUS_SATURATED 0x01u
#define STATUS_FRESH 0x02u /* a measurement since the last read of REG_COUNT_LOW */
#define STATUS_RESERVED 0xFCu

void twi_slave_init(uint8_t address);
/* Publish a new count; the ISR serves high and low bytes of one and the same count. */
void twi_slave_publish(uint16_t count, uint8_t status);

#endif
