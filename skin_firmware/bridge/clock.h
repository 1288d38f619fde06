/* Milliseconds since start from Timer0, for device time and the host watchdog. */
#ifndef SKIN_CLOCK_H
#define SKIN_CLOCK_H

#include <stdint.h>

void clock_init(void);
/* Milliseconds since clock_init, wrapping at 2^32 (READINGS device time). */
uint32_t clock_millis(void);

#endif
