/* CRC-16/CCITT-FALSE of protocol frames (docs/protocol.md §2). */
#ifndef SKIN_CRC16_H
#define SKIN_CRC16_H

#include <stdint.h>

#define CRC16_INIT 0xFFFFu

/* Fold one byte into a running CRC: polynomial 0x1021, not reflected, no final XOR. */
uint16_t crc16_update(uint16_t crc, uint8_t byte);

/* The CRC of len bytes from CRC16_INIT; "123456789" gives 0x29B1. */
uint16_t crc16(const uint8_t *data, uint16_t len);

#endif
