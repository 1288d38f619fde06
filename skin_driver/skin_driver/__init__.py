"""The driver node, its backends (sim, serial, i2c), the serial codec and the device twin."""
