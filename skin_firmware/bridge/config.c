/* Settings from EEPROM, checked field by field; the defaults are the default skin's. */
#include "config.h"

#include <avr/eeprom.h>
#include <string.h>

#include "../common/crc16.h"

static void defaults(bridge_config_t *config)
{
	memset(config, 0, sizeof *config);
	config->magic[0] = CONFIG_MAGIC_0;
	config->magic[1] = CONFIG_MAGIC_1;
	config->layout = CONFIG_LAYOUT;
	config->segments = 1;
	config->baud = DEFAULT_BAUD;
	config->max_pressure = DEFAULT_MAX_PRESSURE;
	config->host_timeout_ms = DEFAULT_HOST_TIMEOUT_MS;
	config->half_band = DEFAULT_HALF_BAND;
	/* The default skin (skin_model: sensors 0x10-0x15, regulators 0x20-0x23). */
	for (uint8_t i = 0; i < SENSORS_PER_SEGMENT; i++)
		config->addresses[0][i] = (uint8_t)(0x10 + i);
	for (uint8_t i = 0; i < ACTUATORS_PER_SEGMENT; i++)
		config->addresses[0][SENSORS_PER_SEGMENT + i] = (uint8_t)(0x20 + i);
}

static uint8_t valid(const bridge_config_t *config)
{
	if (config->segments < 1 || config->segments > BRIDGE_MAX_SEGMENTS)
		return 0;
	if (config->baud != 115200ul && config->baud != 1000000ul)
		return 0;
	/* Inside the regulators' 0-30 psi span (206843 Pa), and not zero (protocol §3). */
	if (config->max_pressure == 0 || config->max_pressure > 206842ul)
		return 0;
	if (config->host_timeout_ms < 20 || config->host_timeout_ms > 10000)
		return 0;
	for (uint8_t s = 0; s < config->segments; s++)
		for (uint8_t d = 0; d < DEVICES_PER_SEGMENT; d++) {
			uint8_t address = config->addresses[s][d];
			if (address < 0x08 || address > 0x77)
				return 0;
		}
	return 1;
}

config_source_t config_load(bridge_config_t *config)
{
	bridge_config_t stored;
	eeprom_read_block(&stored, (const void *)0, sizeof stored);
	defaults(config);
	if (stored.magic[0] == 0xFF && stored.magic[1] == 0xFF)
		return CONFIG_BLANK;
	if (stored.magic[0] != CONFIG_MAGIC_0 || stored.magic[1] != CONFIG_MAGIC_1 ||
	    stored.layout != CONFIG_LAYOUT ||
	    crc16((const uint8_t *)&stored, sizeof stored - 2) != stored.crc)
		return CONFIG_CORRUPT;
	if (!valid(&stored))
		return CONFIG_REFUSED;
	memcpy(config, &stored, sizeof stored);
	return CONFIG_FROM_EEPROM;
}
