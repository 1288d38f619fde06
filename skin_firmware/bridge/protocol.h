/* Message types, request checks and answer bodies of protocol version 1 (docs/protocol.md §3). */
#ifndef SKIN_PROTOCOL_H
#define SKIN_PROTOCOL_H

#include <stdint.h>

#define MSG_PING 0x01u
#define MSG_SET_AND_POLL 0x02u
#define MSG_VENT_ALL 0x03u
#define MSG_PONG 0x81u
#define MSG_READINGS 0x82u
#define MSG_ERROR 0xEEu

#define ERR_UNEXPECTED_TYPE 1u
#define ERR_SEGMENT_COUNT 2u
#define ERR_BUS_FAULT 3u
#define ERR_INTERNAL 4u

#define STATUS_WATCHDOG_VENTED 0x01u
#define STATUS_VENTED 0x02u
#define STATUS_CLAMPED 0x04u
#define STATUS_SENSOR_FAULT 0x08u
#define STATUS_REGULATOR_FAULT 0x10u
#define STATUS_RESERVED 0xE0u

#define PROTOCOL_MAX_SEGMENTS 8u
#define SENSORS_PER_SEGMENT 6u
#define ACTUATORS_PER_SEGMENT 4u
#define COUNT_FAILED 0xFFFFu
#define ERROR_TEXT_MAX 64u

/* Offsets into a frame (header first). */
#define BODY 4u
#define SETPOINTS_PER_SEGMENT 16u
#define READINGS_HEAD 6u
#define SAMPLE_SIZE 28u

/* What a decoded frame asks of the device. */
typedef enum {
	REQUEST_INVALID = 0, /* unknown type, or a body of the wrong length: malformed, dropped */
	REQUEST_PING,
	REQUEST_SET_AND_POLL,
	REQUEST_VENT_ALL,
	REQUEST_UNEXPECTED   /* a valid frame of a type the device does not serve */
} request_t;

/* Check type and body length of a decoded frame of length bytes (header, body, CRC). */
request_t protocol_classify(const uint8_t *frame, uint16_t length);

/* SET_AND_POLL fields; the frame must have been classified REQUEST_SET_AND_POLL. */
static inline uint8_t protocol_segments(const uint8_t *frame) { return frame[BODY]; }
uint32_t protocol_setpoint(const uint8_t *frame, uint8_t segment, uint8_t actuator);

/* Answer bodies, written into frame from BODY on; each returns the body length. */
uint16_t protocol_pong(uint8_t *frame, uint8_t segments, uint32_t max_pressure,
		       uint16_t host_timeout_ms);
uint16_t protocol_readings(uint8_t *frame, uint32_t device_time_ms, uint8_t status,
			   uint8_t segments);
void protocol_put_count(uint8_t *frame, uint8_t segment, uint8_t sensor, uint16_t count);
void protocol_put_pressure(uint8_t *frame, uint8_t segment, uint8_t actuator, int32_t pressure);
/* Or a status bit into a READINGS body already written. */
void protocol_add_status(uint8_t *frame, uint8_t status);
/* An ERROR with text: bytes outside printable ASCII become '?', the text is cut at 64. */
uint16_t protocol_error(uint8_t *frame, uint8_t code, const char *text);

/* A bounded text builder for ERROR texts, without printf. */
typedef struct {
	char text[ERROR_TEXT_MAX + 1];
	uint8_t length;
} message_t;

void message_init(message_t *message);
void message_text(message_t *message, const char *text);
void message_unsigned(message_t *message, uint32_t value);
void message_hex(message_t *message, uint8_t value);

#endif
