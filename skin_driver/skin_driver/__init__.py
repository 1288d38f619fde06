"""The driver node, its device backends (sim, serial, i2c), the serial codec and the device twin."""
