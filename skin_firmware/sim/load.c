/* A plain ELF has no .mmcu section: the chip and clock come from the caller. */
#include "load.h"

#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "sim_elf.h"

avr_t *load_firmware(const char *program, const char *elf, const char *mcu)
{
	fflush(stdout);
	int real_stdout = dup(STDOUT_FILENO);
	dup2(STDERR_FILENO, STDOUT_FILENO);
	avr_t *avr = NULL;
	elf_firmware_t firmware;
	memset(&firmware, 0, sizeof firmware);
	if (elf_read_firmware(elf, &firmware) != 0) {
		fprintf(stderr, "%s: cannot read %s\n", program, elf);
	} else {
		snprintf(firmware.mmcu, sizeof firmware.mmcu, "%s", mcu);
		firmware.frequency = 16000000;
		avr = avr_make_mcu_by_name(firmware.mmcu);
		if (!avr) {
			fprintf(stderr, "%s: unknown MCU %s\n", program, mcu);
		} else {
			avr_init(avr);
			avr->log = LOG_ERROR;
			avr_load_firmware(avr, &firmware);
		}
	}
	fflush(stdout);
	dup2(real_stdout, STDOUT_FILENO);
	close(real_stdout);
	return avr;
}
