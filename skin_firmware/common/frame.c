/* The receiver splits the stream at 0x00 and checks each frame in the order protocol §2 gives. */
#include "frame.h"

#include "crc16.h"

void frame_rx_init(frame_rx_t *rx)
{
	rx->fill = 0;
	rx->length = 0;
	rx->discarding = 0;
	rx->counters.frames = 0;
	rx->counters.oversize = 0;
	rx->counters.malformed = 0;
	rx->counters.crc_errors = 0;
	rx->counters.version_errors = 0;
}

static rx_result_t finish(frame_rx_t *rx)
{
	uint16_t encoded = rx->fill;
	rx->fill = 0;
	if (rx->discarding) {
		rx->discarding = 0;
		return RX_NONE;
	}
	if (encoded == 0)
		return RX_NONE;
	int16_t decoded = cobs_decode_in_place(rx->frame, encoded);
	if (decoded < (int16_t)FRAME_OVERHEAD) {
		rx->counters.malformed++;
		return RX_MALFORMED;
	}
	uint16_t size = (uint16_t)decoded;
	uint16_t expected = (uint16_t)(rx->frame[size - 2] | ((uint16_t)rx->frame[size - 1] << 8));
	if (crc16(rx->frame, (uint16_t)(size - 2)) != expected) {
		rx->counters.crc_errors++;
		return RX_CRC;
	}
	if (rx->frame[0] != FRAME_VERSION) {
		rx->counters.version_errors++;
		return RX_VERSION;
	}
	rx->length = size;
	rx->counters.frames++;
	return RX_FRAME;
}

rx_result_t frame_rx_byte(frame_rx_t *rx, uint8_t byte)
{
	if (byte == 0)
		return finish(rx);
	if (rx->discarding)
		return RX_NONE;
	if (rx->fill >= FRAME_ENCODED_MAX) {
		rx->counters.oversize++;
		rx->fill = 0;
		rx->discarding = 1;
		return RX_OVERSIZE;
	}
	rx->frame[rx->fill++] = byte;
	return RX_NONE;
}

void frame_rx_reject(frame_rx_t *rx)
{
	rx->counters.frames--;
	rx->counters.malformed++;
}

uint16_t frame_send(uint8_t *frame, uint8_t type, uint16_t seq, uint16_t body,
		    cobs_sink_t sink, void *context)
{
	if (body > FRAME_MAX - FRAME_OVERHEAD)
		return 0;
	frame[0] = FRAME_VERSION;
	frame[1] = type;
	frame[2] = (uint8_t)seq;
	frame[3] = (uint8_t)(seq >> 8);
	uint16_t size = (uint16_t)(FRAME_HEADER + body);
	uint16_t crc = crc16(frame, size);
	frame[size] = (uint8_t)crc;
	frame[size + 1] = (uint8_t)(crc >> 8);
	uint16_t sent = cobs_encode(frame, (uint16_t)(size + 2), sink, context);
	sink(0, context);
	return (uint16_t)(sent + 1);
}
