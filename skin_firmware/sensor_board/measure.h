/* The capacitive sensor's RC charge and discharge times, in instruction cycles (IC). */
#ifndef SKIN_MEASURE_H
#define SKIN_MEASURE_H

#include <stdint.h>

/* What measure_count gives when either edge did not come within 0xFFFF cycles. */
#define COUNT_SATURATED 0xFFFEu

void measure_init(void);
/*
 * One measurement: charge the sensor through the drive resistor from 0 V until the sense pin
 * reads high, then discharge it until it reads low; the count is the sum of both times in CPU
 * cycles (Timer1 at prescaler 1, captured on ICP1), at most COUNT_SATURATED.
 */
uint16_t measure_count(void);

#endif
