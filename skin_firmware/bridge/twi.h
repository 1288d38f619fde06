/* Interrupt-driven I2C (TWI) master with per-transfer timeout, bus check and bus recovery. */
#ifndef SKIN_TWI_H
#define SKIN_TWI_H

#include <stdint.h>

typedef enum {
	TWI_OK = 0,
	TWI_NACK_ADDRESS, /* nobody acknowledged the address */
	TWI_NACK_DATA,    /* the device refused a byte written to it */
	TWI_TIMEOUT,      /* the transfer did not finish in time (a held clock, a lost bus) */
	TWI_BUS_STUCK     /* SDA or SCL held low while the bus should be idle, not recovered */
} twi_status_t;

#define TWI_BUFFER 8u

void twi_init(void);
/*
 * Write wlen bytes to a 7-bit address, then (if rlen) read rlen bytes after a repeated start.
 * At most TWI_BUFFER bytes each way. Blocks for at most about 2 ms.
 */
twi_status_t twi_transfer(uint8_t address, const uint8_t *write, uint8_t wlen, uint8_t *read,
			  uint8_t rlen);
/*
 * Free a bus a slave holds low: up to nine clock pulses, then a STOP (NXP UM10204 §3.1.16).
 * Returns TWI_OK when both lines are high again, else TWI_BUS_STUCK.
 */
twi_status_t twi_recover(void);

#endif
