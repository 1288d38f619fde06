/* Protocol frames on a byte stream: the receiver's checks and the sender (docs/protocol.md §2). */
#ifndef SKIN_FRAME_H
#define SKIN_FRAME_H

#include <stdint.h>

#include "cobs.h"

#define FRAME_VERSION 0x01u
/* A frame before COBS, header and CRC included. */
#define FRAME_MAX 254u
/* Its encoding without the delimiter. */
#define FRAME_ENCODED_MAX 255u
#define FRAME_HEADER 4u
#define FRAME_OVERHEAD 6u

/* What one received byte completed. */
typedef enum {
	RX_NONE = 0,   /* nothing yet, or an empty frame (idle fill) */
	RX_FRAME,      /* a frame with a good CRC and version: frame_rx_t.frame, .length */
	RX_OVERSIZE,   /* more than FRAME_ENCODED_MAX bytes before a delimiter */
	RX_MALFORMED,  /* bad COBS or shorter than header and CRC */
	RX_CRC,        /* CRC mismatch */
	RX_VERSION     /* good CRC, another protocol version */
} rx_result_t;

typedef struct {
	uint16_t frames;
	uint16_t oversize;
	uint16_t malformed;
	uint16_t crc_errors;
	uint16_t version_errors;
} frame_counters_t;

typedef struct {
	/* Encoded bytes since the last delimiter, decoded in place when it arrives. */
	uint8_t frame[FRAME_ENCODED_MAX];
	uint16_t fill;
	/* Size of the frame the last RX_FRAME decoded. */
	uint16_t length;
	uint8_t discarding;
	frame_counters_t counters;
} frame_rx_t;

void frame_rx_init(frame_rx_t *rx);

/*
 * Take one byte off the line. On RX_FRAME, rx->frame holds the decoded frame (header, body,
 * CRC) and rx->length its size, valid until the next call. Type and body are the caller's to
 * check (frame_rx_reject counts a frame it refuses as malformed).
 */
rx_result_t frame_rx_byte(frame_rx_t *rx, uint8_t byte);

/* Count an RX_FRAME the caller found malformed (unknown type, wrong body length). */
void frame_rx_reject(frame_rx_t *rx);

static inline uint8_t frame_type(const uint8_t *frame) { return frame[1]; }
static inline uint16_t frame_seq(const uint8_t *frame)
{
	return (uint16_t)(frame[2] | ((uint16_t)frame[3] << 8));
}

/*
 * Finish and send a frame whose header and body the caller wrote into frame[0 .. 3 + body]:
 * set the version, type and seq, append the CRC, send a COBS encoding and the delimiter.
 * frame must have room for FRAME_HEADER + body + 2 bytes; body at most FRAME_MAX - 6.
 * Returns the bytes sent, or 0 when the body is too long (nothing sent).
 */
uint16_t frame_send(uint8_t *frame, uint8_t type, uint16_t seq, uint16_t body,
		    cobs_sink_t sink, void *context);

#endif
