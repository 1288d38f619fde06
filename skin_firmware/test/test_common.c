/* Host tests of framing, CRC and the protocol bodies: gcc -Wall -Wextra -Werror, no AVR. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../bridge/protocol.h"
#include "../bridge/units.h"
#include "../common/cobs.h"
#include "../common/crc16.h"
#include "../common/frame.h"

static int failures;

#define CHECK(condition)                                                            \
	do {                                                                         \
		if (!(condition)) {                                                  \
			fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, \
				#condition);                                         \
			failures++;                                                  \
		}                                                                    \
	} while (0)

typedef struct {
	uint8_t bytes[600];
	uint16_t length;
} wire_t;

static void to_wire(uint8_t byte, void *context)
{
	wire_t *wire = (wire_t *)context;
	if (wire->length < sizeof wire->bytes)
		wire->bytes[wire->length++] = byte;
}

/* Parse "01 02 ab" into bytes; returns the count. */
static uint16_t hex(const char *text, uint8_t *out)
{
	uint16_t count = 0;
	while (*text) {
		if (*text == ' ' || *text == '\n') {
			text++;
			continue;
		}
		out[count++] = (uint8_t)strtoul((char[3]){text[0], text[1], 0}, NULL, 16);
		text += 2;
	}
	return count;
}

static int same(const wire_t *wire, const char *expected)
{
	uint8_t bytes[600];
	uint16_t count = hex(expected, bytes);
	if (count != wire->length || memcmp(bytes, wire->bytes, count) != 0) {
		fprintf(stderr, "  got     ");
		for (uint16_t i = 0; i < wire->length; i++)
			fprintf(stderr, "%02x ", wire->bytes[i]);
		fprintf(stderr, "\n  wanted  %s\n", expected);
		return 0;
	}
	return 1;
}

/* Feed wire bytes to a receiver; return the last result that was not RX_NONE. */
static rx_result_t receive(frame_rx_t *rx, const uint8_t *bytes, uint16_t count)
{
	rx_result_t last = RX_NONE;
	for (uint16_t i = 0; i < count; i++) {
		rx_result_t result = frame_rx_byte(rx, bytes[i]);
		if (result != RX_NONE)
			last = result;
	}
	return last;
}

static void test_crc_check_value(void)
{
	CHECK(crc16((const uint8_t *)"123456789", 9) == 0x29B1);
	CHECK(crc16((const uint8_t *)"", 0) == 0xFFFF);
}

static void test_cobs_edge_cases(void)
{
	uint8_t data[600];
	wire_t wire;
	/* A full 254-byte run: code 0xFF and no final code (canonical). */
	memset(data, 0xAA, 254);
	wire.length = 0;
	CHECK(cobs_encode(data, 254, to_wire, &wire) == 255);
	CHECK(wire.bytes[0] == 0xFF && wire.length == 255);
	int16_t decoded = cobs_decode_in_place(wire.bytes, wire.length);
	CHECK(decoded == 254 && memcmp(wire.bytes, data, 254) == 0);
	/* The same run with PacketSerial's final 0x01 decodes to the same bytes. */
	memset(wire.bytes + 1, 0xAA, 254);
	wire.bytes[0] = 0xFF;
	wire.bytes[255] = 0x01;
	CHECK(cobs_decode_in_place(wire.bytes, 256) == 254);
	/* Trailing and leading zeros. */
	const uint8_t zeros[] = {0, 1, 0};
	wire.length = 0;
	cobs_encode(zeros, 3, to_wire, &wire);
	CHECK(same(&wire, "01 02 01 01"));
	CHECK(cobs_decode_in_place(wire.bytes, wire.length) == 3);
	CHECK(memcmp(wire.bytes, zeros, 3) == 0);
	/* A code past the end, a code 0 and an empty input are malformed. */
	uint8_t overrun[] = {0x05, 0x01, 0x02};
	CHECK(cobs_decode_in_place(overrun, 3) == -1);
	uint8_t zero_code[] = {0x02, 0x01, 0x00, 0x01};
	CHECK(cobs_decode_in_place(zero_code, 4) == -1);
	CHECK(cobs_decode_in_place(overrun, 0) == -1);
}

static void test_cobs_round_trips_random_frames(void)
{
	uint32_t state = 12345;
	for (int run = 0; run < 20000; run++) {
		uint8_t data[254];
		uint16_t length = (uint16_t)(1 + (state = state * 1103515245u + 12345u) % 254);
		for (uint16_t i = 0; i < length; i++) {
			state = state * 1103515245u + 12345u;
			/* Many zeros and many long runs, where COBS has its corner cases. */
			data[i] = (state >> 16) % 4 == 0 ? 0 : (uint8_t)(state >> 24 | 1);
		}
		wire_t wire = {.length = 0};
		uint16_t sent = cobs_encode(data, length, to_wire, &wire);
		CHECK(sent == wire.length && sent <= length + 1);
		CHECK(memchr(wire.bytes, 0, wire.length) == NULL);
		CHECK(cobs_decode_in_place(wire.bytes, wire.length) == (int16_t)length);
		if (memcmp(wire.bytes, data, length) != 0) {
			failures++;
			fprintf(stderr, "round trip %d differs\n", run);
			return;
		}
	}
}

static void test_example_frames_are_produced(void)
{
	uint8_t frame[FRAME_MAX];
	wire_t wire = {.length = 0};
	/* READINGS of §8: one segment, time 1000 ms, SENSOR_FAULT, a failed h2 board. */
	protocol_readings(frame, 1000, STATUS_SENSOR_FAULT, 1);
	const uint16_t counts[] = {20450, 20960, 21300, 21610, 30010, COUNT_FAILED};
	for (uint8_t i = 0; i < 6; i++)
		protocol_put_count(frame, 0, i, counts[i]);
	const int32_t pressures[] = {99950, 0, 0, 0};
	for (uint8_t i = 0; i < 4; i++)
		protocol_put_pressure(frame, 0, i, pressures[i]);
	frame_send(frame, MSG_READINGS, 0x0102, 34, to_wire, &wire);
	CHECK(same(&wire, "07 01 82 02 01 e8 03 01 12 08 01 e2 4f e0 51 34 53 6a 54 3a 75 ff ff 6e "
			  "86 01 01 01 01 01 01 01 01 01 01 01 01 01 03 0a e4 00"));
	wire.length = 0;
	frame_send(frame, MSG_PONG, 0x0102, protocol_pong(frame, 1, 172369, 500), to_wire, &wire);
	CHECK(same(&wire, "09 01 81 02 01 01 51 a1 02 05 f4 01 af 29 00"));
	wire.length = 0;
	message_t message;
	message_init(&message);
	message_text(&message, "serving ");
	message_unsigned(&message, 1);
	message_text(&message, " segments, got ");
	message_unsigned(&message, 2);
	frame_send(frame, MSG_ERROR, 0x0102, protocol_error(frame, ERR_SEGMENT_COUNT, message.text),
		   to_wire, &wire);
	CHECK(same(&wire, "22 01 ee 02 01 02 19 73 65 72 76 69 6e 67 20 31 20 73 65 67 6d 65 6e "
			  "74 73 2c 20 67 6f 74 20 32 2f 86 00"));
}

static void test_example_requests_are_accepted(void)
{
	frame_rx_t rx;
	frame_rx_init(&rx);
	uint8_t bytes[64];
	uint16_t count = hex("09 01 02 02 01 01 a0 86 01 01 01 01 01 01 01 01 01 04 51 a1 02 03 b9 9d 00", bytes);
	CHECK(receive(&rx, bytes, count) == RX_FRAME);
	CHECK(protocol_classify(rx.frame, rx.length) == REQUEST_SET_AND_POLL);
	CHECK(frame_seq(rx.frame) == 0x0102 && protocol_segments(rx.frame) == 1);
	CHECK(protocol_setpoint(rx.frame, 0, 0) == 100000 && protocol_setpoint(rx.frame, 0, 1) == 0);
	CHECK(protocol_setpoint(rx.frame, 0, 3) == 172369);
	count = hex("07 01 01 02 01 07 b3 00", bytes);
	CHECK(receive(&rx, bytes, count) == RX_FRAME);
	CHECK(protocol_classify(rx.frame, rx.length) == REQUEST_PING);
	count = hex("07 01 03 03 01 56 ee 00", bytes);
	CHECK(receive(&rx, bytes, count) == RX_FRAME);
	CHECK(protocol_classify(rx.frame, rx.length) == REQUEST_VENT_ALL && frame_seq(rx.frame) == 0x0103);
	/* A device-to-host frame is known and intact: unexpected, not malformed. */
	count = hex("09 01 81 02 01 01 51 a1 02 05 f4 01 af 29 00", bytes);
	CHECK(receive(&rx, bytes, count) == RX_FRAME);
	CHECK(protocol_classify(rx.frame, rx.length) == REQUEST_UNEXPECTED);
	CHECK(rx.counters.frames == 4 && rx.counters.malformed == 0);
}

static void send_frame(frame_rx_t *rx, uint8_t type, uint16_t body, uint8_t version,
		       rx_result_t expected)
{
	uint8_t frame[FRAME_MAX];
	memset(frame, 0, sizeof frame);
	wire_t wire = {.length = 0};
	frame_send(frame, type, 7, body, to_wire, &wire);
	if (version != FRAME_VERSION) {
		/* Rebuild with another version and a valid CRC. */
		uint8_t raw[FRAME_MAX];
		memcpy(raw, frame, FRAME_HEADER + body);
		raw[0] = version;
		uint16_t crc = crc16(raw, (uint16_t)(FRAME_HEADER + body));
		raw[FRAME_HEADER + body] = (uint8_t)crc;
		raw[FRAME_HEADER + body + 1] = (uint8_t)(crc >> 8);
		wire.length = 0;
		cobs_encode(raw, (uint16_t)(FRAME_HEADER + body + 2), to_wire, &wire);
		to_wire(0, &wire);
	}
	CHECK(receive(rx, wire.bytes, wire.length) == expected);
}

static void test_receiver_counts_and_resynchronises(void)
{
	frame_rx_t rx;
	frame_rx_init(&rx);
	send_frame(&rx, MSG_PING, 0, 2, RX_VERSION);
	CHECK(rx.counters.version_errors == 1);
	/* A flipped bit: CRC error, and the next intact frame still gets through. */
	uint8_t bytes[64];
	uint16_t count = hex("07 01 01 02 01 07 b2 00 07 01 01 02 01 07 b3 00", bytes);
	rx_result_t first = RX_NONE;
	for (uint16_t i = 0; i < 8; i++)
		if (frame_rx_byte(&rx, bytes[i]) != RX_NONE)
			first = RX_CRC;
	CHECK(first == RX_CRC && rx.counters.crc_errors == 1);
	CHECK(receive(&rx, bytes + 8, (uint16_t)(count - 8)) == RX_FRAME);
	/* Empty frames are idle fill: neither decoded nor counted. */
	uint8_t delimiters[] = {0, 0, 0};
	CHECK(receive(&rx, delimiters, 3) == RX_NONE);
	/* Too short after COBS. */
	uint8_t short_frame[] = {0x04, 0x01, 0x01, 0x02, 0x00};
	CHECK(receive(&rx, short_frame, 5) == RX_MALFORMED);
	/* 300 bytes without a delimiter: one oversize, then resynchronised. */
	uint8_t garbage[300];
	memset(garbage, 0x55, sizeof garbage);
	CHECK(receive(&rx, garbage, sizeof garbage) == RX_OVERSIZE);
	CHECK(rx.counters.oversize == 1);
	uint8_t end = 0;
	CHECK(frame_rx_byte(&rx, end) == RX_NONE);
	CHECK(receive(&rx, bytes + 8, (uint16_t)(count - 8)) == RX_FRAME);
	/* 255 encoded bytes is the most a frame may have: a 254-byte frame gets through. */
	send_frame(&rx, MSG_SET_AND_POLL, FRAME_MAX - FRAME_OVERHEAD, FRAME_VERSION, RX_FRAME);
	CHECK(rx.length == FRAME_MAX);
	CHECK(protocol_classify(rx.frame, rx.length) == REQUEST_INVALID);
}

static void test_classify_refuses_wrong_bodies(void)
{
	uint8_t frame[FRAME_MAX];
	memset(frame, 0, sizeof frame);
	frame[1] = MSG_SET_AND_POLL;
	frame[BODY] = 2;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 1 + 32) == REQUEST_SET_AND_POLL);
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 1 + 16) == REQUEST_INVALID);
	frame[BODY] = 0;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 1) == REQUEST_INVALID);
	frame[BODY] = 9;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 1 + 144) == REQUEST_INVALID);
	frame[1] = MSG_PING;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 1) == REQUEST_INVALID);
	frame[1] = 0x7F;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD) == REQUEST_INVALID);
	frame[1] = MSG_READINGS;
	frame[BODY + 4] = 0x20;
	frame[BODY + 5] = 1;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 34) == REQUEST_INVALID);
	frame[BODY + 4] = 0x1F;
	CHECK(protocol_classify(frame, FRAME_OVERHEAD + 34) == REQUEST_UNEXPECTED);
}

static void test_error_text_is_bounded_and_printable(void)
{
	uint8_t frame[FRAME_MAX];
	char text[100];
	memset(text, 'x', sizeof text);
	text[3] = '\n';
	text[99] = 0;
	CHECK(protocol_error(frame, ERR_INTERNAL, text) == 2 + ERROR_TEXT_MAX);
	CHECK(frame[BODY + 1] == ERROR_TEXT_MAX && frame[BODY + 2 + 3] == '?');
	message_t message;
	message_init(&message);
	for (int i = 0; i < 30; i++)
		message_text(&message, "abc");
	CHECK(message.length == ERROR_TEXT_MAX && message.text[ERROR_TEXT_MAX] == 0);
	message_init(&message);
	message_hex(&message, 0x2a);
	message_unsigned(&message, 4294967295u);
	CHECK(strcmp(message.text, "0x2a4294967295") == 0);
}

/* The formulas of skin_driver's i2c backend in double, against which the fixed point is held. */
static const double span = 30.0 * 6894.757293168;

static double pa_to_adc(double pressure) { return 1023.0 * (0.1 + 0.8 * pressure / span); }
static double adc_pa(double adc) { return (adc / 1023.0 - 0.1) * span / 0.8; }

static void test_units_agree_with_the_i2c_backend_everywhere(void)
{
	int wrong = 0;
	for (uint32_t p = 0; p <= SENSOR_SPAN_PA; p++)
		if (setpoint_code(p, 255) != (uint8_t)lround((pa_to_adc((double)p) - 1.5) / 4.0))
			wrong++;
	CHECK(wrong == 0);
	wrong = 0;
	for (uint16_t adc = 0; adc < 1024; adc++)
		if (adc_to_pa(adc) != (int32_t)lround(adc_pa(adc)))
			wrong++;
	CHECK(wrong == 0);
	/* skin_driver.i2c_backend.max_setpoint_code of these limits. */
	CHECK(setpoint_ceiling(172369) == 195);
	CHECK(setpoint_ceiling(100000) == 124);
	CHECK(setpoint_ceiling(50000) == 74);
	CHECK(setpoint_ceiling(20000) == 44);
	CHECK(setpoint_ceiling(1) == 25);
	CHECK(setpoint_ceiling(206842) == 229);
	for (uint32_t limit = 1; limit <= SENSOR_SPAN_PA; limit += 97) {
		uint8_t ceiling = setpoint_ceiling(limit);
		/* The ceiling stands for at most the limit, the next byte for more. */
		CHECK(adc_pa(4.0 * ceiling + 1.5) <= (double)limit);
		CHECK(adc_pa(4.0 * (ceiling + 1) + 1.5) > (double)limit);
		CHECK(setpoint_code(limit, ceiling) <= ceiling);
	}
}

int main(void)
{
	test_units_agree_with_the_i2c_backend_everywhere();
	test_crc_check_value();
	test_cobs_edge_cases();
	test_cobs_round_trips_random_frames();
	test_example_frames_are_produced();
	test_example_requests_are_accepted();
	test_receiver_counts_and_resynchronises();
	test_classify_refuses_wrong_bodies();
	test_error_text_is_bounded_and_printable();
	if (failures) {
		fprintf(stderr, "%d check(s) failed\n", failures);
		return 1;
	}
	printf("skin_firmware host tests: all passed\n");
	return 0;
}
