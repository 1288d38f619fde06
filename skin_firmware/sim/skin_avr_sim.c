/*
 * skin_avr_sim: runs a bridge firmware ELF in simavr and wires it to the world.
 *
 * - USART0 to a pseudo-terminal of its own, with backpressure: simulated time stops while the
 *   host is not reading (simavr's uart_pty part drops bytes and links a fixed /tmp path).
 * - The TWI bus to a peer over a socket (--bus-fd, a socketpair from the Python process that
 *   holds the plant and its register-level devices): every bus event is one request and one
 *   answer, stamped with the simulated time, so the plant steps on the firmware's clock.
 * - The bus lines' pull-ups, and the peer's faults the chip can only meet electrically: SDA
 *   held low, a brown-out reset, a hung firmware (the chip's own watchdog must reset it).
 * - Simulated time paced to the wall clock (--speed), since a busy AVR runs faster than real
 *   time and sleeps only in SLEEP.
 *
 * stdout: the pty's slave path, one line. stderr: log lines and, at exit, the cycle figures.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_eeprom.h"
#include "avr_ioport.h"
#include "avr_twi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_irq.h"

#include "load.h"

/*
 * Bus events to the peer: kind, 7-bit address, data, flags, then the simulated time in ns.
 * START and TICK wait for an answer: ack, a byte count, control bits, a pad byte, then the
 * first 8 bytes a read transfer would return, which the harness clocks out itself. WRITE and
 * END (data: the bytes the master read) go without an answer, so a register read costs two
 * round trips instead of six.
 */
enum { BUS_START = 'S', BUS_WRITE = 'W', BUS_END = 'E', BUS_STOP = 'P', BUS_TICK = 'T' };
#define BUS_FLAG_READ 0x01u /* START: SLA+R */
#define READ_AHEAD 8u
/* Control bits of every answer. */
#define CONTROL_SDA_LOW 0x01u
#define CONTROL_BROWN_OUT 0x02u
#define CONTROL_HANG 0x04u
#define TICK_NS 10000000ull /* a bus tick every 10 ms of simulated time */
#define SLICE_NS 1000000ull /* pace and serve the pty every 1 ms of simulated time */
#define OUT_SIZE 8192u
#define IN_SIZE 1024u
#define MCUSR_ADDRESS 0x54u /* data space, ATmega328P and ATmega2560 */
#define UCSR0B_ADDRESS 0xC1u
#define RXEN0_BIT 4u
#define BORF_BIT 2u

typedef struct {
	avr_t *avr;
	int bus;
	int master;
	int slave;
	char slave_path[128];
	const char *link;
	double speed;
	uint8_t sda_bit;
	uint8_t scl_bit;
	char bus_port;
	uint8_t address;      /* 7-bit address of the transfer under way */
	uint8_t reading;      /* a read transfer is under way */
	uint8_t ahead[READ_AHEAD];
	uint8_t read_count;
	uint8_t sda_low;
	uint8_t pending;      /* control bits the main loop has still to act on */
	uint32_t hang_pc;     /* byte address of a `rjmp .` (avr-libc's __stop_program) */
	uint64_t next_tick;
	/* Bytes from the chip to the host, and from the host to the chip. */
	uint8_t out[OUT_SIZE];
	size_t out_len;
	uint8_t in[IN_SIZE];
	size_t in_len;
	size_t in_pos;
	int uart_xon;
	avr_irq_t *uart_input;
	avr_irq_t *twi_input;
	/* The cycle figures: from a request's delimiter into the chip to the answer's out. */
	uint64_t request_cycle;
	uint64_t requests;
	uint64_t busy_cycles;
	uint64_t max_cycles;
	uint64_t bus_events;
	/* Bytes clocked on the bus (addresses and data): simavr 1.6 takes 9 us a byte whatever
	 * TWBR says, 22.5 us at 400 kHz on the chip. */
	uint64_t bus_bytes;
} harness_t;

static volatile sig_atomic_t stopping;

static void on_signal(int signum)
{
	(void)signum;
	stopping = 1;
}

static uint64_t sim_ns(const harness_t *h)
{
	return (uint64_t)((double)h->avr->cycle * 1e9 / (double)h->avr->frequency);
}

static uint64_t wall_ns(void)
{
	struct timespec now;
	clock_gettime(CLOCK_MONOTONIC, &now);
	return (uint64_t)now.tv_sec * 1000000000ull + (uint64_t)now.tv_nsec;
}

static void fail(const char *what)
{
	fprintf(stderr, "skin_avr_sim: %s: %s\n", what, strerror(errno));
	exit(1);
}

static int full_io(int fd, void *buffer, size_t size, int writing)
{
	uint8_t *bytes = buffer;
	size_t done = 0;
	while (done < size) {
		ssize_t n = writing ? write(fd, bytes + done, size - done)
				    : read(fd, bytes + done, size - done);
		if (n < 0 && errno == EINTR && !stopping)
			continue;
		if (n <= 0)
			return -1;
		done += (size_t)n;
	}
	return 0;
}

static void set_sda(harness_t *h, uint8_t low)
{
	avr_ioport_external_t external = {
		.name = (unsigned long)h->bus_port,
		.mask = (uint8_t)((1u << h->sda_bit) | (1u << h->scl_bit)),
		.value = (uint8_t)((low ? 0u : (1u << h->sda_bit)) | (1u << h->scl_bit)),
	};
	avr_ioctl(h->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(h->bus_port), &external);
	avr_raise_irq(avr_io_getirq(h->avr, AVR_IOCTL_IOPORT_GETIRQ(h->bus_port), h->sda_bit),
		      low ? 0 : 1);
	avr_raise_irq(avr_io_getirq(h->avr, AVR_IOCTL_IOPORT_GETIRQ(h->bus_port), h->scl_bit), 1);
	h->sda_low = low;
}

/* Take the peer's control bits; a reset or a hang waits for the main loop (act_on_control),
 * since the core must not be reset from inside one of its own bus callbacks. */
static void apply_control(harness_t *h, uint8_t control)
{
	uint8_t low = (control & CONTROL_SDA_LOW) ? 1u : 0u;
	if (low != h->sda_low) {
		fprintf(stderr, "skin_avr_sim: SDA %s\n", low ? "held low" : "released");
		set_sda(h, low);
	}
	h->pending |= (uint8_t)(control & (CONTROL_BROWN_OUT | CONTROL_HANG));
}

static void act_on_control(harness_t *h)
{
	if (h->pending & CONTROL_BROWN_OUT) {
		fprintf(stderr, "skin_avr_sim: brown-out reset\n");
		avr_reset(h->avr);
		h->avr->data[MCUSR_ADDRESS] |= (uint8_t)(1u << BORF_BIT);
		set_sda(h, h->sda_low);
		h->reading = 0;
	}
	if ((h->pending & CONTROL_HANG) && h->hang_pc) {
		/* The firmware stops in a loop, as after a wild jump: only its watchdog saves it. */
		fprintf(stderr, "skin_avr_sim: firmware hung at 0x%x\n", h->hang_pc);
		h->avr->pc = h->hang_pc;
	}
	h->pending = 0;
}

static void bus_send(harness_t *h, uint8_t kind, uint8_t address, uint8_t data, uint8_t flags)
{
	uint8_t request[12] = {kind, address, data, flags};
	uint64_t now = sim_ns(h);
	memcpy(request + 4, &now, sizeof now);
	if (full_io(h->bus, request, sizeof request, 1)) {
		fprintf(stderr, "skin_avr_sim: bus peer gone\n");
		stopping = 1;
	}
	h->bus_events++;
}

/* A START or TICK and its answer; returns the ack. */
static uint8_t bus_exchange(harness_t *h, uint8_t kind, uint8_t address, uint8_t flags)
{
	bus_send(h, kind, address, 0, flags);
	uint8_t answer[4 + READ_AHEAD];
	if (stopping || full_io(h->bus, answer, sizeof answer, 0)) {
		stopping = 1;
		memset(answer, 0, sizeof answer);
	}
	/* A TICK can fall inside a transfer (between two of its bytes): only a START's answer
	 * holds the bytes of a read. */
	if (kind == BUS_START)
		memcpy(h->ahead, answer + 4, READ_AHEAD);
	apply_control(h, answer[2]);
	return answer[0];
}

static void end_read(harness_t *h)
{
	if (h->reading)
		bus_send(h, BUS_END, h->address, h->read_count, 0);
	h->reading = 0;
	h->read_count = 0;
}

/* The master side of simavr's TWI: answer each event as the slave the peer plays. */
static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	harness_t *h = param;
	avr_twi_msg_irq_t message;
	message.u.v = value;
	uint8_t msg = (uint8_t)message.u.twi.msg;
	if (msg & TWI_COND_STOP) {
		end_read(h);
		bus_send(h, BUS_STOP, h->address, 0, 0);
	}
	if (msg & (TWI_COND_START | TWI_COND_WRITE | TWI_COND_READ))
		h->bus_bytes++;
	if (msg & TWI_COND_START) {
		end_read(h);
		/* The address byte: 7-bit address and R/W. */
		uint8_t sla = (uint8_t)message.u.twi.addr;
		h->address = (uint8_t)(sla >> 1);
		uint8_t ack = bus_exchange(h, BUS_START, h->address, (uint8_t)(sla & 1u));
		h->reading = (uint8_t)(ack && (sla & 1u));
		if (ack)
			avr_raise_irq(h->twi_input, avr_twi_irq_msg(TWI_COND_ACK, sla, 1));
	}
	if (msg & TWI_COND_WRITE) {
		bus_send(h, BUS_WRITE, h->address, (uint8_t)message.u.twi.data, 0);
		/* The skin's devices acknowledge every byte of a transfer they acknowledged. */
		avr_raise_irq(h->twi_input, avr_twi_irq_msg(TWI_COND_ACK, message.u.twi.addr, 1));
	}
	if (msg & TWI_COND_READ) {
		uint8_t data = 0xFF;
		if (h->reading && h->read_count < READ_AHEAD)
			data = h->ahead[h->read_count];
		if (h->reading)
			h->read_count++;
		avr_raise_irq(h->twi_input, avr_twi_irq_msg(TWI_COND_READ, message.u.twi.addr, data));
	}
}

/* What the chip sent, to the host as far as the pty takes it now. */
static void flush_out(harness_t *h)
{
	while (h->out_len) {
		ssize_t n = write(h->master, h->out, h->out_len);
		if (n <= 0)
			break;
		memmove(h->out, h->out + n, h->out_len - (size_t)n);
		h->out_len -= (size_t)n;
	}
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	harness_t *h = param;
	uint8_t byte = (uint8_t)value;
	if (h->out_len < OUT_SIZE)
		h->out[h->out_len++] = byte;
	/* A whole frame goes to the host at once, not at the next slice. */
	if (byte == 0)
		flush_out(h);
	if (byte == 0 && h->request_cycle) {
		uint64_t cycles = h->avr->cycle - h->request_cycle;
		h->busy_cycles += cycles;
		if (cycles > h->max_cycles)
			h->max_cycles = cycles;
		h->requests++;
		h->request_cycle = 0;
	}
}

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	(void)value;
	((harness_t *)param)->uart_xon = 1;
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	(void)value;
	((harness_t *)param)->uart_xon = 0;
}

/* simavr's own sleep paces a sleeping core to the wall clock with usleep; the harness paces
 * all of simulated time itself, so a SLEEP costs nothing here. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
	(void)avr;
	(void)how_long;
}

static void open_pty(harness_t *h)
{
	if (openpty(&h->master, &h->slave, h->slave_path, NULL, NULL) < 0)
		fail("openpty");
	struct termios raw;
	if (tcgetattr(h->slave, &raw) == 0) {
		cfmakeraw(&raw);
		tcsetattr(h->slave, TCSANOW, &raw);
	}
	fcntl(h->master, F_SETFL, fcntl(h->master, F_GETFL) | O_NONBLOCK);
	if (h->link) {
		struct stat existing;
		if (lstat(h->link, &existing) == 0 && !S_ISLNK(existing.st_mode)) {
			fprintf(stderr, "skin_avr_sim: %s exists and is not a symlink; not replacing it\n",
				h->link);
			exit(1);
		}
		/* Replace the link atomically: to the host, the same device plugged in again. */
		char temporary[512];
		snprintf(temporary, sizeof temporary, "%s.%d", h->link, (int)getpid());
		unlink(temporary);
		if (symlink(h->slave_path, temporary) < 0 || rename(temporary, h->link) < 0)
			fail("link");
	}
}

/* Move bytes between the pty and the chip; returns 1 while the host is behind on reading. */
static int serve_pty(harness_t *h)
{
	flush_out(h);
	if (h->in_pos == h->in_len) {
		h->in_pos = h->in_len = 0;
		ssize_t n = read(h->master, h->in, IN_SIZE);
		if (n > 0)
			h->in_len = (size_t)n;
	}
	/* A UART whose receiver is off drops what arrives: hold the host's bytes until the
	 * firmware has enabled it, as the host's first PING would otherwise be lost at boot. */
	if (!(h->avr->data[UCSR0B_ADDRESS] & (1u << RXEN0_BIT)))
		return h->out_len > OUT_SIZE / 2;
	while (h->in_pos < h->in_len && h->uart_xon) {
		uint8_t byte = h->in[h->in_pos++];
		if (byte == 0)
			h->request_cycle = h->avr->cycle;
		avr_raise_irq(h->uart_input, byte);
	}
	return h->out_len > OUT_SIZE / 2;
}

static void load_eeprom(harness_t *h, const char *path)
{
	uint8_t image[4096];
	FILE *file = fopen(path, "rb");
	if (!file)
		fail(path);
	size_t size = fread(image, 1, sizeof image, file);
	fclose(file);
	avr_eeprom_desc_t desc = {.ee = image, .offset = 0, .size = (uint32_t)size};
	/* simavr 1.6's EEPROM ioctl answers -1 on success too; only -2 is a refusal. */
	if (avr_ioctl(h->avr, AVR_IOCTL_EEPROM_SET, &desc) == -2) {
		fprintf(stderr, "skin_avr_sim: %s does not fit the EEPROM\n", path);
		exit(2);
	}
}

static void usage(void)
{
	fprintf(stderr,
		"usage: skin_avr_sim --elf FILE --bus-fd N [--mcu atmega328p] [--eeprom FILE]\n"
		"                    [--link PATH] [--speed 1.0] [--hang-pc ADDRESS]\n");
	exit(2);
}

int main(int argc, char **argv)
{
	static harness_t h;
	const char *elf = NULL, *mcu = "atmega328p", *eeprom = NULL;
	h.bus = -1;
	h.speed = 1.0;
	static const struct option options[] = {
		{"elf", required_argument, 0, 'e'},  {"mcu", required_argument, 0, 'm'},
		{"bus-fd", required_argument, 0, 'b'}, {"eeprom", required_argument, 0, 'E'},
		{"link", required_argument, 0, 'l'}, {"speed", required_argument, 0, 's'},
		{"hang-pc", required_argument, 0, 'H'}, {0, 0, 0, 0},
	};
	int option;
	while ((option = getopt_long(argc, argv, "", options, NULL)) != -1) {
		switch (option) {
		case 'e': elf = optarg; break;
		case 'm': mcu = optarg; break;
		case 'b': h.bus = atoi(optarg); break;
		case 'E': eeprom = optarg; break;
		case 'l': h.link = optarg; break;
		case 's': h.speed = atof(optarg); break;
		case 'H': h.hang_pc = (uint32_t)strtoul(optarg, NULL, 0); break;
		default: usage();
		}
	}
	if (!elf || h.bus < 0 || !(h.speed > 0.0))
		usage();
	/* Without SA_RESTART: a signal must end a read of the bus that waits for a gone peer. */
	struct sigaction stop_action;
	memset(&stop_action, 0, sizeof stop_action);
	stop_action.sa_handler = on_signal;
	sigaction(SIGINT, &stop_action, NULL);
	sigaction(SIGTERM, &stop_action, NULL);
	signal(SIGPIPE, SIG_IGN);

	h.avr = load_firmware("skin_avr_sim", elf, mcu);
	if (!h.avr)
		return 2;
	h.avr->sleep = no_sleep;
	if (eeprom)
		load_eeprom(&h, eeprom);
	int mega = strcmp(mcu, "atmega2560") == 0;
	h.bus_port = mega ? 'D' : 'C';
	h.sda_bit = mega ? 1 : 4;
	h.scl_bit = mega ? 0 : 5;
	set_sda(&h, 0);

	uint32_t flags = 0;
	avr_ioctl(h.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
	h.uart_input = avr_io_getirq(h.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
	avr_irq_register_notify(avr_io_getirq(h.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
				uart_out_hook, &h);
	avr_irq_register_notify(avr_io_getirq(h.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
				uart_xon_hook, &h);
	avr_irq_register_notify(avr_io_getirq(h.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
				uart_xoff_hook, &h);
	h.uart_xon = 1;
	h.twi_input = avr_io_getirq(h.avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
	avr_irq_register_notify(avr_io_getirq(h.avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
				twi_hook, &h);

	open_pty(&h);
	printf("%s\n", h.slave_path);
	fflush(stdout);
	fprintf(stderr, "skin_avr_sim: %s on %s, %s%s\n", elf, mcu, h.slave_path,
		h.link ? " (linked)" : "");

	/* Simulated time starts with the peer: its first answer says it is serving the bus. */
	bus_exchange(&h, BUS_TICK, 0, 0);
	h.next_tick = TICK_NS;
	uint64_t wall_start = wall_ns();
	uint64_t slice_end = 0;
	uint64_t behind = 0;
	while (!stopping) {
		int state = avr_run(h.avr);
		if (state == cpu_Done || state == cpu_Crashed) {
			fprintf(stderr, "skin_avr_sim: firmware stopped (state %d)\n", state);
			break;
		}
		if (h.pending)
			act_on_control(&h);
		uint64_t now = sim_ns(&h);
		if (now < slice_end)
			continue;
		slice_end = now + SLICE_NS;
		if (now >= h.next_tick) {
			h.next_tick = now + TICK_NS;
			bus_exchange(&h, BUS_TICK, 0, 0);
		}
		/* Backpressure: simulated time waits while the host has not read what it was sent. */
		while (serve_pty(&h) && !stopping) {
			struct pollfd writable = {.fd = h.master, .events = POLLOUT};
			poll(&writable, 1, 10);
			wall_start += 10000000ull;
		}
		/* Pace: wait (for host bytes or the wall clock) while simulated time is ahead; a
		 * byte from the host ends the wait at once. */
		uint64_t due = wall_start + (uint64_t)((double)now / h.speed);
		uint64_t wall = wall_ns();
		if (due > wall) {
			uint64_t wait = due - wall;
			struct timespec timeout = {(time_t)(wait / 1000000000ull), (long)(wait % 1000000000ull)};
			struct pollfd readable = {.fd = h.master, .events = POLLIN};
			/* Host bytes go into the UART as they arrive, not at the next slice. */
			if (ppoll(&readable, 1, &timeout, NULL) > 0 && (readable.revents & POLLIN))
				serve_pty(&h);
		} else if (wall - due > behind) {
			behind = wall - due;
		}
	}
	fprintf(stderr,
		"skin_avr_sim: stopped at %.3f s simulated; %llu requests, busy cycles mean %.0f "
		"max %llu; %llu bus events, %llu bus bytes; at most %.1f ms behind the wall clock\n",
		(double)sim_ns(&h) / 1e9, (unsigned long long)h.requests,
		h.requests ? (double)h.busy_cycles / (double)h.requests : 0.0,
		(unsigned long long)h.max_cycles, (unsigned long long)h.bus_events,
		(unsigned long long)h.bus_bytes, (double)behind / 1e6);
	if (h.link) {
		char target[256];
		ssize_t n = readlink(h.link, target, sizeof target - 1);
		if (n > 0) {
			target[n] = 0;
			if (strcmp(target, h.slave_path) == 0)
				unlink(h.link);
		}
	}
	return 0;
}
