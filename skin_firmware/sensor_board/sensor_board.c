/*
 * The capacitive sensor's signal-conditioning board: measures the sensor continuously and
 * serves its latest count on I2C. Its address is EEPROM byte 0 when that holds a 7-bit address
 * (0x08-0x77), else 0x10 (sensor v1 of the default skin).
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "measure.h"
#include "twi_slave.h"

#define DEFAULT_ADDRESS 0x10u

void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
	MCUSR = 0;
	wdt_disable();
}

int main(void)
{
	uint8_t address = eeprom_read_byte((const uint8_t *)0);
	if (address < 0x08 || address > 0x77)
		address = DEFAULT_ADDRESS;
	measure_init();
	twi_slave_init(address);
	sei();
	wdt_enable(WDTO_120MS);
	for (;;) {
		uint16_t count = measure_count();
		twi_slave_publish(count, count == COUNT_SATURATED ? STATUS_SATURATED : 0);
		wdt_reset();
	}
}
