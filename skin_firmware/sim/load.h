/* Loading a firmware ELF into a new simavr core, for both harnesses. */
#ifndef SKIN_SIM_LOAD_H
#define SKIN_SIM_LOAD_H

#include "sim_avr.h"

/*
 * A core of the named MCU at 16 MHz with the ELF loaded, or NULL (after a message on stderr
 * naming the program) when the file or the MCU is not known. simavr's own progress lines go to
 * stderr: stdout is the harnesses' channel to their callers.
 */
avr_t *load_firmware(const char *program, const char *elf, const char *mcu);

#endif
