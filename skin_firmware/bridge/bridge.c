/*
 * The Arduino bridge (docs/protocol.md): frames from the host, one bus poll per SET_AND_POLL,
 * the host watchdog (§5) in the main loop and the AVR watchdog against the firmware's own hangs.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <stdint.h>

#include "../common/frame.h"
#include "clock.h"
#include "config.h"
#include "devices.h"
#include "protocol.h"
#include "twi.h"
#include "uart.h"
#include "units.h"

/* Why the chip last reset, read before anything clears it. */
static uint8_t reset_cause __attribute__((section(".noinit")));

/* A watchdog reset leaves the watchdog running at its shortest period: stop it first. */
void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
	reset_cause = MCUSR;
	MCUSR = 0;
	wdt_disable();
}

static bridge_config_t config;
static frame_rx_t rx;
static uint8_t tx[FRAME_MAX];
static uint8_t ceiling;
/* Regulators that must be told to run automatically again: after a vent, all of them. */
static uint8_t manual;
static uint8_t round_robin;
static uint8_t armed;
static uint8_t watchdog_vented;
static uint32_t last_command;

static void send(uint8_t type, uint16_t seq, uint16_t body)
{
	frame_send(tx, type, seq, body, uart_sink, 0);
}

static void send_error(uint16_t seq, uint8_t code, const char *text)
{
	send(MSG_ERROR, seq, protocol_error(tx, code, text));
}

static uint8_t address(uint8_t segment, uint8_t device)
{
	return config.addresses[segment][device];
}

/* Vent every regulator that answers; returns the last failure, if any. */
static twi_status_t vent_all(void)
{
	twi_status_t worst = TWI_OK;
	for (uint8_t s = 0; s < config.segments; s++)
		for (uint8_t a = 0; a < ACTUATORS_PER_SEGMENT; a++) {
			twi_status_t status = regulator_vent(address(s, SENSORS_PER_SEGMENT + a));
			if (status != TWI_OK)
				worst = status;
		}
	manual = 1;
	return worst;
}

/* A bus that failed mid-cycle: free it, vent what answers, tell the host (protocol §3). */
static void bus_fault(uint16_t seq, twi_status_t status)
{
	twi_recover();
	vent_all();
	armed = 0;
	send_error(seq, ERR_BUS_FAULT,
		   status == TWI_BUS_STUCK ? "i2c bus held low, not recovered" : "i2c transfer timed out");
}

static uint8_t bus_failed(twi_status_t status)
{
	return status == TWI_TIMEOUT || status == TWI_BUS_STUCK;
}

/* Read every board and regulator into a READINGS body; returns 0 after a bus fault. */
static uint8_t poll(uint16_t seq, uint8_t status)
{
	uint16_t body = protocol_readings(tx, clock_millis(), status, config.segments);
	for (uint8_t s = 0; s < config.segments; s++) {
		for (uint8_t i = 0; i < SENSORS_PER_SEGMENT; i++) {
			uint16_t count = COUNT_FAILED;
			twi_status_t result = sensor_count(address(s, i), &count);
			if (bus_failed(result)) {
				bus_fault(seq, result);
				return 0;
			}
			if (result != TWI_OK)
				count = COUNT_FAILED;
			if (count == COUNT_FAILED)
				protocol_add_status(tx, STATUS_SENSOR_FAULT);
			protocol_put_count(tx, s, i, count);
		}
		for (uint8_t a = 0; a < ACTUATORS_PER_SEGMENT; a++) {
			uint16_t adc = ADC_GARBAGE;
			twi_status_t result = regulator_pressure(address(s, SENSORS_PER_SEGMENT + a), &adc);
			if (bus_failed(result)) {
				bus_fault(seq, result);
				return 0;
			}
			int32_t pressure = 0;
			if (result != TWI_OK || adc == ADC_GARBAGE)
				protocol_add_status(tx, STATUS_REGULATOR_FAULT);
			else
				pressure = adc_to_pa(adc);
			protocol_put_pressure(tx, s, a, pressure);
		}
	}
	send(MSG_READINGS, seq, body);
	return 1;
}

static void refuse_count(uint16_t seq, uint8_t got)
{
	message_t message;
	message_init(&message);
	message_text(&message, "serving ");
	message_unsigned(&message, config.segments);
	message_text(&message, " segments, got ");
	message_unsigned(&message, got);
	send_error(seq, ERR_SEGMENT_COUNT, message.text);
}

static void refused_setpoint(uint16_t seq, uint8_t regulator, twi_status_t status)
{
	message_t message;
	message_init(&message);
	message_text(&message, "regulator ");
	message_hex(&message, regulator);
	message_text(&message, status == TWI_NACK_ADDRESS ? " did not answer" : " refused its set point");
	vent_all();
	armed = 0;
	send_error(seq, ERR_INTERNAL, message.text);
}

static void set_and_poll(const uint8_t *frame, uint16_t seq)
{
	uint8_t n = protocol_segments(frame);
	if (n != config.segments) {
		refuse_count(seq, n);
		return;
	}
	uint8_t status = 0;
	uint16_t regulators = (uint16_t)config.segments * ACTUATORS_PER_SEGMENT;
	for (uint8_t s = 0; s < config.segments; s++)
		for (uint8_t a = 0; a < ACTUATORS_PER_SEGMENT; a++) {
			uint8_t regulator = address(s, SENSORS_PER_SEGMENT + a);
			uint32_t pressure = protocol_setpoint(frame, s, a);
			if (pressure > config.max_pressure) {
				pressure = config.max_pressure;
				status |= STATUS_CLAMPED;
			}
			/* A regulator that browned out restarts in manual hold, deaf to set points:
			 * one of them is told again each cycle, all of them after a vent. */
			uint16_t index = (uint16_t)s * ACTUATORS_PER_SEGMENT + a;
			twi_status_t result = TWI_OK;
			if (manual || index == round_robin)
				result = regulator_automatic(regulator, config.half_band);
			if (result == TWI_OK)
				result = regulator_setpoint(regulator, setpoint_code(pressure, ceiling));
			if (bus_failed(result)) {
				bus_fault(seq, result);
				return;
			}
			if (result != TWI_OK) {
				refused_setpoint(seq, regulator, result);
				return;
			}
		}
	manual = 0;
	round_robin = (uint8_t)((round_robin + 1u) % regulators);
	armed = 1;
	last_command = clock_millis();
	if (watchdog_vented) {
		status |= STATUS_WATCHDOG_VENTED;
		watchdog_vented = 0;
	}
	poll(seq, status);
}

static void vent_request(uint16_t seq)
{
	twi_status_t result = vent_all();
	armed = 0;
	if (bus_failed(result)) {
		bus_fault(seq, result);
		return;
	}
	uint8_t status = STATUS_VENTED;
	if (watchdog_vented) {
		status |= STATUS_WATCHDOG_VENTED;
		watchdog_vented = 0;
	}
	poll(seq, status);
}

static void handle(const uint8_t *frame, uint16_t length)
{
	uint16_t seq = frame_seq(frame);
	switch (protocol_classify(frame, length)) {
	case REQUEST_PING:
		send(MSG_PONG, seq,
		     protocol_pong(tx, config.segments, config.max_pressure, config.host_timeout_ms));
		break;
	case REQUEST_SET_AND_POLL:
		set_and_poll(frame, seq);
		break;
	case REQUEST_VENT_ALL:
		vent_request(seq);
		break;
	case REQUEST_UNEXPECTED: {
		message_t message;
		message_init(&message);
		message_text(&message, "type ");
		message_hex(&message, frame_type(frame));
		message_text(&message, " is not served");
		send_error(seq, ERR_UNEXPECTED_TYPE, message.text);
		break;
	}
	case REQUEST_INVALID:
	default:
		/* Malformed: dropped and counted, never answered (its seq cannot be trusted). */
		frame_rx_reject(&rx);
		break;
	}
}

static void host_watchdog(void)
{
	if (armed && clock_millis() - last_command >= config.host_timeout_ms) {
		vent_all();
		armed = 0;
		watchdog_vented = 1;
	}
}

/*
 * Sleep (idle mode: timers and the UART run) until an interrupt: a received byte, or Timer0's
 * millisecond tick, which brings the host watchdog round again. Interrupts are off between the
 * check and the sleep, so a byte cannot arrive unseen; SLEEP runs before the I flag takes.
 */
static void idle(void)
{
	set_sleep_mode(SLEEP_MODE_IDLE);
	cli();
	if (!uart_pending()) {
		sleep_enable();
		sei();
		sleep_cpu();
		sleep_disable();
	}
	sei();
}

int main(void)
{
	(void)config_load(&config);
	ceiling = setpoint_ceiling(config.max_pressure);
	frame_rx_init(&rx);
	clock_init();
	uart_init(config.baud);
	twi_init();
	sei();
	wdt_enable(WDTO_500MS);
	/* Power-up vent (protocol §5): whatever the regulators held before, they release. */
	vent_all();
	/* A reset the host did not ask for is a device fault it must hear of: it vents and
	 * reconnects. Not so a bad EEPROM block: the external reset of every port open would
	 * repeat the ERROR for ever. The bridge runs on its defaults, which PONG shows. */
	if (reset_cause & _BV(WDRF))
		send_error(0, ERR_INTERNAL, "restarted by the AVR watchdog");
	else if (reset_cause & _BV(BORF))
		send_error(0, ERR_INTERNAL, "restarted after a brown-out");
	for (;;) {
		wdt_reset();
		int16_t byte;
		while ((byte = uart_read()) >= 0) {
			if (frame_rx_byte(&rx, (uint8_t)byte) == RX_FRAME)
				handle(rx.frame, rx.length);
			wdt_reset();
		}
		host_watchdog();
		idle();
	}
}
