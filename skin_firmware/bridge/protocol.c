/* Pure protocol code of the bridge: no I/O, so the host's gcc tests it too. */
#include "protocol.h"

#include "../common/frame.h"

static uint32_t get_u32(const uint8_t *p)
{
	return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void put_u16(uint8_t *p, uint16_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
	p[2] = (uint8_t)(v >> 16);
	p[3] = (uint8_t)(v >> 24);
}

/* A body of head bytes whose last one is a segment count n, then n items of size bytes. */
static uint8_t segments_fit(const uint8_t *body, uint16_t length, uint8_t head, uint8_t size)
{
	if (length < head)
		return 0;
	uint8_t n = body[head - 1];
	return n >= 1 && n <= PROTOCOL_MAX_SEGMENTS && length == head + (uint16_t)n * size;
}

request_t protocol_classify(const uint8_t *frame, uint16_t length)
{
	if (length < FRAME_OVERHEAD)
		return REQUEST_INVALID;
	const uint8_t *body = frame + BODY;
	uint16_t size = (uint16_t)(length - FRAME_OVERHEAD);
	switch (frame_type(frame)) {
	case MSG_PING:
		return size == 0 ? REQUEST_PING : REQUEST_INVALID;
	case MSG_VENT_ALL:
		return size == 0 ? REQUEST_VENT_ALL : REQUEST_INVALID;
	case MSG_SET_AND_POLL:
		return segments_fit(body, size, 1, SETPOINTS_PER_SEGMENT) ? REQUEST_SET_AND_POLL
									  : REQUEST_INVALID;
	/* The device-to-host types are known: intact, they are answered UNEXPECTED_TYPE. */
	case MSG_PONG:
		return size == 7 ? REQUEST_UNEXPECTED : REQUEST_INVALID;
	case MSG_READINGS:
		if (!segments_fit(body, size, READINGS_HEAD, SAMPLE_SIZE) ||
		    (body[4] & STATUS_RESERVED))
			return REQUEST_INVALID;
		return REQUEST_UNEXPECTED;
	case MSG_ERROR:
		return size >= 2 && size == 2u + body[1] ? REQUEST_UNEXPECTED : REQUEST_INVALID;
	default:
		return REQUEST_INVALID;
	}
}

uint32_t protocol_setpoint(const uint8_t *frame, uint8_t segment, uint8_t actuator)
{
	return get_u32(frame + BODY + 1 + segment * SETPOINTS_PER_SEGMENT + actuator * 4u);
}

uint16_t protocol_pong(uint8_t *frame, uint8_t segments, uint32_t max_pressure,
		       uint16_t host_timeout_ms)
{
	uint8_t *body = frame + BODY;
	body[0] = segments;
	put_u32(body + 1, max_pressure);
	put_u16(body + 5, host_timeout_ms);
	return 7;
}

uint16_t protocol_readings(uint8_t *frame, uint32_t device_time_ms, uint8_t status,
			   uint8_t segments)
{
	uint8_t *body = frame + BODY;
	put_u32(body, device_time_ms);
	body[4] = status;
	body[5] = segments;
	return (uint16_t)(READINGS_HEAD + (uint16_t)segments * SAMPLE_SIZE);
}

void protocol_put_count(uint8_t *frame, uint8_t segment, uint8_t sensor, uint16_t count)
{
	put_u16(frame + BODY + READINGS_HEAD + segment * SAMPLE_SIZE + sensor * 2u, count);
}

void protocol_put_pressure(uint8_t *frame, uint8_t segment, uint8_t actuator, int32_t pressure)
{
	put_u32(frame + BODY + READINGS_HEAD + segment * SAMPLE_SIZE + 12u + actuator * 4u,
		(uint32_t)pressure);
}

void protocol_add_status(uint8_t *frame, uint8_t status) { frame[BODY + 4] |= status; }

uint16_t protocol_error(uint8_t *frame, uint8_t code, const char *text)
{
	uint8_t *body = frame + BODY;
	uint8_t length = 0;
	while (text[length] && length < ERROR_TEXT_MAX) {
		char c = text[length];
		body[2 + length] = (c >= 0x20 && c <= 0x7E) ? (uint8_t)c : (uint8_t)'?';
		length++;
	}
	body[0] = code;
	body[1] = length;
	return (uint16_t)(2u + length);
}

void message_init(message_t *message)
{
	message->length = 0;
	message->text[0] = 0;
}

void message_text(message_t *message, const char *text)
{
	while (*text && message->length < ERROR_TEXT_MAX)
		message->text[message->length++] = *text++;
	message->text[message->length] = 0;
}

void message_unsigned(message_t *message, uint32_t value)
{
	char digits[10];
	uint8_t count = 0;
	do {
		digits[count++] = (char)('0' + value % 10u);
		value /= 10u;
	} while (value && count < sizeof digits);
	while (count && message->length < ERROR_TEXT_MAX)
		message->text[message->length++] = digits[--count];
	message->text[message->length] = 0;
}

void message_hex(message_t *message, uint8_t value)
{
	static const char hex[] = "0123456789abcdef";
	char text[5] = {'0', 'x', hex[value >> 4], hex[value & 0x0F], 0};
	message_text(message, text);
}
