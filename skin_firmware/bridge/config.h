/* The bridge's settings: built-in defaults, overridden by a checked block in EEPROM. */
#ifndef SKIN_CONFIG_H
#define SKIN_CONFIG_H

#include <stdint.h>

#include "protocol.h"

#ifndef BRIDGE_MAX_SEGMENTS
#define BRIDGE_MAX_SEGMENTS 8u
#endif

#define DEFAULT_BAUD 115200ul
/* 25 psi in whole Pa, the stack's MAX_PRESSURE. */
#define DEFAULT_MAX_PRESSURE 172369ul
#define DEFAULT_HOST_TIMEOUT_MS 500u
/* The regulators' power-up half band, set point units (1.47 psi each side). */
#define DEFAULT_HALF_BAND 10u

#define CONFIG_MAGIC_0 'S'
#define CONFIG_MAGIC_1 'K'
#define CONFIG_LAYOUT 1u
#define DEVICES_PER_SEGMENT (SENSORS_PER_SEGMENT + ACTUATORS_PER_SEGMENT)

/*
 * The EEPROM block at address 0, little-endian, 97 bytes (README "EEPROM settings"):
 * magic "SK", layout 1, segments, baud u32, max pressure u32 Pa, host timeout u16 ms,
 * half band u8, then per segment (8 slots) the 7-bit addresses of sensors v1..v4, h1, h2 and
 * regulators a1..a4, and a CRC-16/CCITT-FALSE of everything before it.
 */
typedef struct {
	uint8_t magic[2];
	uint8_t layout;
	uint8_t segments;
	uint32_t baud;
	uint32_t max_pressure;
	uint16_t host_timeout_ms;
	uint8_t half_band;
	uint8_t addresses[PROTOCOL_MAX_SEGMENTS][DEVICES_PER_SEGMENT];
	uint16_t crc;
} __attribute__((packed)) bridge_config_t;

/* Why the built-in defaults were used, or CONFIG_FROM_EEPROM. */
typedef enum {
	CONFIG_FROM_EEPROM = 0,
	CONFIG_BLANK,     /* no block: a fresh chip */
	CONFIG_CORRUPT,   /* a block whose CRC or layout does not match */
	CONFIG_REFUSED    /* a block whose values are out of range */
} config_source_t;

config_source_t config_load(bridge_config_t *config);

#endif
