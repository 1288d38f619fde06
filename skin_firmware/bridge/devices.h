/* The skin's I2C devices: the lab's pressure regulators and the capacitive sensor boards. */
#ifndef SKIN_DEVICES_H
#define SKIN_DEVICES_H

#include <stdint.h>

#include "twi.h"

/* The regulator's register array (docs/design.md §6). */
#define REG_SETPOINT_HIGH 16u
#define REG_DESIRED_STATE 18u
#define REG_PRESSURE_HIGH 19u
#define REG_HALF_BAND 21u
#define REG_OPERATION_MODE 22u
#define MODE_AUTOMATIC 0u
#define MODE_MANUAL 1u
#define STATE_RELEASE 0u

twi_status_t regulator_setpoint(uint8_t address, uint8_t code);
/* Automatic bang-bang with half band: after a vent, and round robin against brown-outs. */
twi_status_t regulator_automatic(uint8_t address, uint8_t half_band);
/* Set point 0, then manual release: the vent valve opens whatever the sensor reads. */
twi_status_t regulator_vent(uint8_t address);
/* What regulator_pressure gives for an answer that cannot be the regulator's. */
#define ADC_GARBAGE 0xFFFFu

/* The 10-bit code of the pressure sensor, or ADC_GARBAGE when bits 5..0 of its low byte are
 * not zero. */
twi_status_t regulator_pressure(uint8_t address, uint16_t *adc);
/* What sensor_count gives for an answer whose check or reserved status bits are wrong. */
#define SENSOR_GARBAGE 0xFFFFu
#define SENSOR_STATUS_RESERVED 0xFCu

/* The board's count, or SENSOR_GARBAGE when its answer does not check. */
twi_status_t sensor_count(uint8_t address, uint16_t *count);

#endif
