/* COBS encoding to a byte sink and in-place decoding, both bounded by their lengths. */
#include "cobs.h"

uint16_t cobs_encode(const uint8_t *data, uint16_t len, cobs_sink_t sink, void *context)
{
	uint16_t sent = 0;
	uint16_t start = 0;
	for (;;) {
		/* A block is the bytes up to the next zero, at most 254 of them. */
		uint16_t end = start;
		while (end < len && data[end] != 0 && end - start < 254)
			end++;
		uint8_t code = (uint8_t)(end - start + 1);
		sink(code, context);
		sent++;
		for (uint16_t i = start; i < end; i++) {
			sink(data[i], context);
			sent++;
		}
		if (end >= len)
			return sent;
		/* A zero ends the block and is implied by its code; a full run has no zero. */
		start = (code == 0xFF) ? end : end + 1;
	}
}

int16_t cobs_decode_in_place(uint8_t *buffer, uint16_t len)
{
	if (len == 0)
		return -1;
	uint16_t in = 0;
	uint16_t out = 0;
	while (in < len) {
		uint8_t code = buffer[in];
		uint16_t end = in + code;
		if (code == 0 || end > len)
			return -1;
		for (uint16_t i = in + 1; i < end; i++) {
			if (buffer[i] == 0)
				return -1;
			buffer[out++] = buffer[i];
		}
		in = end;
		if (in < len && code != 0xFF)
			buffer[out++] = 0;
	}
	return (int16_t)out;
}
