# skin_firmware: the bridge for the ATmega328P (Uno) and ATmega2560 (Mega), the sensor board,
# host tests of framing and CRC, and the simavr harness. `make help` lists the targets.

BUILD ?= build
F_CPU := 16000000UL
AVR_CC := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
WARNINGS := -Wall -Wextra -Werror
AVR_FLAGS := -std=gnu11 -Os $(WARNINGS) -DF_CPU=$(F_CPU) -ffunction-sections -fdata-sections \
	-fshort-enums -Wl,--gc-sections
HOST_CC ?= gcc
HOST_FLAGS := -std=c11 -O2 $(WARNINGS)
PORT ?= /dev/ttyACM0

COMMON := common/crc16.c common/cobs.c common/frame.c
BRIDGE := $(COMMON) bridge/protocol.c bridge/units.c bridge/clock.c bridge/uart.c bridge/twi.c \
	bridge/config.c bridge/devices.c bridge/bridge.c
BRIDGE_HEADERS := $(wildcard common/*.h bridge/*.h)
SENSOR := common/crc16.c sensor_board/sensor_board.c sensor_board/measure.c sensor_board/twi_slave.c
SENSOR_HEADERS := $(wildcard sensor_board/*.h)

.PHONY: all firmware test harness size flash clean help

all: firmware harness test

help:
	@echo "make firmware   bridge_uno, bridge_mega and sensor_board: ELF, HEX, flash and RAM use"
	@echo "make test       host tests of framing, CRC and protocol bodies (gcc)"
	@echo "make harness    the simavr harnesses (sim/skin_avr_sim, sim/skin_board_sim)"
	@echo "make flash      flash bridge_uno.hex to an Uno on PORT=$(PORT) with avrdude"

firmware: $(BUILD)/bridge_uno.hex $(BUILD)/bridge_mega.hex $(BUILD)/sensor_board.hex size

$(BUILD)/bridge_uno.elf: $(BRIDGE) $(BRIDGE_HEADERS) | $(BUILD)
	$(AVR_CC) -mmcu=atmega328p $(AVR_FLAGS) -o $@ $(BRIDGE)

$(BUILD)/bridge_mega.elf: $(BRIDGE) $(BRIDGE_HEADERS) | $(BUILD)
	$(AVR_CC) -mmcu=atmega2560 $(AVR_FLAGS) -o $@ $(BRIDGE)

$(BUILD)/sensor_board.elf: $(SENSOR) $(SENSOR_HEADERS) | $(BUILD)
	$(AVR_CC) -mmcu=atmega328p $(AVR_FLAGS) -o $@ $(SENSOR)

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Flash is .text + .data; RAM is .data + .bss + .noinit (the stack grows into what is left).
size: $(BUILD)/bridge_uno.elf $(BUILD)/bridge_mega.elf $(BUILD)/sensor_board.elf
	@./size.sh $(BUILD)/bridge_uno.elf 32768 2048 80
	@./size.sh $(BUILD)/bridge_mega.elf 262144 8192 80
	@./size.sh $(BUILD)/sensor_board.elf 32768 2048 80

test: $(BUILD)/test_common
	$(BUILD)/test_common

$(BUILD)/test_common: test/test_common.c $(COMMON) bridge/protocol.c bridge/units.c $(BRIDGE_HEADERS) | $(BUILD)
	$(HOST_CC) $(HOST_FLAGS) -o $@ test/test_common.c $(COMMON) bridge/protocol.c bridge/units.c -lm

harness: $(BUILD)/skin_avr_sim $(BUILD)/skin_board_sim

# Debian's simavr.pc wants libelf.pc and gl.pc and fails: link by hand.
$(BUILD)/skin_avr_sim: sim/skin_avr_sim.c sim/load.c sim/load.h | $(BUILD)
	$(HOST_CC) -std=gnu11 -O2 $(WARNINGS) -I/usr/include/simavr -o $@ sim/skin_avr_sim.c sim/load.c \
		-lsimavr -lelf -lpthread -lutil

$(BUILD)/skin_board_sim: sim/skin_board_sim.c sim/load.c sim/load.h | $(BUILD)
	$(HOST_CC) -std=gnu11 -O2 $(WARNINGS) -I/usr/include/simavr -o $@ sim/skin_board_sim.c sim/load.c \
		-lsimavr -lelf -lpthread -lutil -lm

flash: $(BUILD)/bridge_uno.hex
	avrdude -p atmega328p -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
