/* CRC-16/CCITT-FALSE: the AVR's avr-libc routine on the chip, the bit-wise loop on a host. */
#include "crc16.h"

#ifdef __AVR__
#include <util/crc16.h>
#endif

uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
#ifdef __AVR__
	/* _crc_xmodem_update is this polynomial unreflected; _crc_ccitt_update is the reflected
	 * variant and would give another CRC (docs/protocol.md §2). */
	return _crc_xmodem_update(crc, byte);
#else
	crc ^= (uint16_t)byte << 8;
	for (uint8_t bit = 0; bit < 8; bit++)
		crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
	return crc;
#endif
}

uint16_t crc16(const uint8_t *data, uint16_t len)
{
	uint16_t crc = CRC16_INIT;
	for (uint16_t i = 0; i < len; i++)
		crc = crc16_update(crc, data[i]);
	return crc;
}
