/*
 * skin_board_sim: runs the sensor board's ELF in simavr with its drive pin wired through an RC
 * model to its input-capture pin, and prints the count the board publishes for each capacitance.
 *
 *   skin_board_sim --elf sensor_board.elf --registers ADDRESS --ohms R CAPACITANCE_F...
 *
 * The RC model: when the drive pin (PD6) rises, the electrode (ICP1, PB0) reads high after
 * R C ln(Vcc / (Vcc - V_IH)); when it falls, low after R C ln(Vcc / V_IL), with the ATmega328P's
 * input thresholds V_IH = 0.6 Vcc and V_IL = 0.3 Vcc (datasheet, pin characteristics, worst case).
 * ADDRESS is the data-space address of the board's `registers` array (avr-nm); the count is read
 * from it after the board has measured each capacitance a few times. One line per capacitance on
 * stdout: the capacitance in F, the count, the status byte, the measurements made.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_ioport.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_irq.h"

#include "load.h"

#define V_IH 0.6
#define V_IL 0.3
#define SETTLE_S 0.05 /* simulated time per capacitance, s: tens of measurements */

typedef struct {
	avr_t *avr;
	avr_irq_t *sense;
	double ohms;
	double farads;
	int level; /* the electrode as the input reads it */
} board_t;

static avr_cycle_count_t sense_high(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)avr;
	(void)when;
	board_t *b = param;
	b->level = 1;
	avr_raise_irq(b->sense, 1);
	return 0;
}

static avr_cycle_count_t sense_low(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)avr;
	(void)when;
	board_t *b = param;
	b->level = 0;
	avr_raise_irq(b->sense, 0);
	return 0;
}

/* The drive pin changed: the electrode crosses the input threshold one RC time later. */
static void drive_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	board_t *b = param;
	double tau = b->ohms * b->farads;
	double seconds = value ? tau * log(1.0 / (1.0 - V_IH)) : tau * log(1.0 / V_IL);
	avr_cycle_count_t cycles = (avr_cycle_count_t)llround(seconds * b->avr->frequency);
	if (cycles < 1)
		cycles = 1;
	avr_cycle_timer_cancel(b->avr, sense_high, b);
	avr_cycle_timer_cancel(b->avr, sense_low, b);
	avr_cycle_timer_register(b->avr, cycles, value ? sense_high : sense_low, b);
}

int main(int argc, char **argv)
{
	const char *elf = NULL;
	uint32_t registers = 0;
	board_t b = {.ohms = 0.0};
	int first = 1;
	while (first + 1 < argc && argv[first][0] == '-') {
		if (!strcmp(argv[first], "--elf"))
			elf = argv[first + 1];
		else if (!strcmp(argv[first], "--registers"))
			/* avr-nm gives data addresses in the 0x800000 space of avr-gcc. */
			registers = (uint32_t)strtoul(argv[first + 1], NULL, 0) & 0xFFFFu;
		else if (!strcmp(argv[first], "--ohms"))
			b.ohms = atof(argv[first + 1]);
		else
			break;
		first += 2;
	}
	if (!elf || !registers || !(b.ohms > 0.0) || first >= argc) {
		fprintf(stderr, "usage: skin_board_sim --elf FILE --registers ADDRESS --ohms R "
				"CAPACITANCE_F...\n");
		return 2;
	}
	b.avr = load_firmware("skin_board_sim", elf, "atmega328p");
	if (!b.avr)
		return 2;
	b.sense = avr_io_getirq(b.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0);
	avr_irq_register_notify(avr_io_getirq(b.avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 6), drive_hook, &b);
	avr_raise_irq(b.sense, 0);
	for (int i = first; i < argc; i++) {
		b.farads = atof(argv[i]);
		uint8_t before = b.avr->data[registers + 5];
		avr_cycle_count_t end = b.avr->cycle + (avr_cycle_count_t)(SETTLE_S * b.avr->frequency);
		while (b.avr->cycle < end) {
			int state = avr_run(b.avr);
			if (state == cpu_Done || state == cpu_Crashed) {
				fprintf(stderr, "skin_board_sim: firmware stopped (state %d)\n", state);
				return 1;
			}
		}
		const uint8_t *r = b.avr->data + registers;
		unsigned count = ((unsigned)r[0] << 8) | r[1];
		printf("%.6e %u %u %u\n", b.farads, count, r[2], (unsigned)(uint8_t)(r[5] - before));
		fflush(stdout);
	}
	return 0;
}
