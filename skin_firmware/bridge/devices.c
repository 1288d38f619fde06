/* Register transfers of the skin's devices (docs/design.md §6, README "The sensor board"). */
#include "devices.h"

#include "../common/crc16.h"

twi_status_t regulator_setpoint(uint8_t address, uint8_t code)
{
	const uint8_t bytes[] = {REG_SETPOINT_HIGH, code};
	return twi_transfer(address, bytes, sizeof bytes, 0, 0);
}

twi_status_t regulator_automatic(uint8_t address, uint8_t half_band)
{
	/* Indices 21 and 22 in one write: the array index advances. */
	const uint8_t bytes[] = {REG_HALF_BAND, half_band, MODE_AUTOMATIC};
	return twi_transfer(address, bytes, sizeof bytes, 0, 0);
}

twi_status_t regulator_vent(uint8_t address)
{
	/* 16 set point 0 (below atmosphere: it keeps releasing), 17 unused, 18 release. */
	const uint8_t setpoint[] = {REG_SETPOINT_HIGH, 0, 0, STATE_RELEASE};
	twi_status_t status = twi_transfer(address, setpoint, sizeof setpoint, 0, 0);
	const uint8_t manual[] = {REG_OPERATION_MODE, MODE_MANUAL};
	twi_status_t second = twi_transfer(address, manual, sizeof manual, 0, 0);
	return status != TWI_OK ? status : second;
}

twi_status_t regulator_pressure(uint8_t address, uint16_t *adc)
{
	const uint8_t index = REG_PRESSURE_HIGH;
	uint8_t bytes[2];
	twi_status_t status = twi_transfer(address, &index, 1, bytes, 2);
	if (status != TWI_OK)
		return status;
	/* The regulator's firmware leaves bits 5..0 zero: anything else is not its answer. */
	*adc = (bytes[1] & 0x3F) ? ADC_GARBAGE
				 : (uint16_t)(((uint16_t)bytes[0] << 2) | (bytes[1] >> 6));
	return TWI_OK;
}

twi_status_t sensor_count(uint8_t address, uint16_t *count)
{
	/* A bare read starts at the board's register 0: count (high byte first), status, and a
	 * CRC-16/CCITT-FALSE of those three, high byte first (README, "The sensor board"). Five
	 * bytes and no index write: 0.14 ms a board at 400 kHz instead of 0.2 ms. */
	uint8_t bytes[5];
	twi_status_t status = twi_transfer(address, 0, 0, bytes, sizeof bytes);
	if (status != TWI_OK)
		return status;
	uint16_t check = (uint16_t)(((uint16_t)bytes[3] << 8) | bytes[4]);
	if (crc16(bytes, 3) != check || (bytes[2] & SENSOR_STATUS_RESERVED))
		*count = SENSOR_GARBAGE;
	else
		*count = (uint16_t)(((uint16_t)bytes[0] << 8) | bytes[1]);
	return TWI_OK;
}
