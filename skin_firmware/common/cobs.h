/* COBS (Cheshire and Baker 1999) for frames of at most 254 bytes (docs/protocol.md §2). */
#ifndef SKIN_COBS_H
#define SKIN_COBS_H

#include <stdint.h>

/* Where encoded bytes go, one at a time (a UART ring on the chip, an array in tests). */
typedef void (*cobs_sink_t)(uint8_t byte, void *context);

/*
 * Send the canonical encoding of len bytes to sink, without the delimiter; return the number
 * of bytes sent (at most len + len / 254 + 1).
 */
uint16_t cobs_encode(const uint8_t *data, uint16_t len, cobs_sink_t sink, void *context);

/*
 * Decode len encoded bytes (no delimiter) in place; return the decoded length, or -1 when a
 * code is 0 or points past the end. Decoding in place is safe: every output byte lands at or
 * before the input byte it came from. A final 0x01 after a 254-byte run (as Arduino's
 * PacketSerial writes it) decodes to the same bytes as the canonical form.
 */
int16_t cobs_decode_in_place(uint8_t *buffer, uint16_t len);

#endif
