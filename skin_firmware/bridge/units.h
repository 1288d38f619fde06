/* Pa to the regulator's set point bytes and its ADC codes to Pa, in integer arithmetic. */
#ifndef SKIN_UNITS_H
#define SKIN_UNITS_H

#include <stdint.h>

/* The regulators' ASDX 030PG span, Pa (30 psi): the highest max pressure a bridge takes. */
#define SENSOR_SPAN_PA 206842ul

/* The highest set point byte whose pressure does not exceed max_pressure (Pa). */
uint8_t setpoint_ceiling(uint32_t max_pressure);
/* The set point byte nearest pressure (Pa, at most SENSOR_SPAN_PA), at most ceiling. */
uint8_t setpoint_code(uint32_t pressure, uint8_t ceiling);
/* Gauge pressure (Pa, rounded) of the regulator's 10-bit ADC code. */
int32_t adc_to_pa(uint16_t adc);

#endif
