"""
Register-level model of a skin's I2C devices (pressure regulators, sensor boards) on a plant.

``SimulatedI2cBus`` answers the subset of ``smbus2.SMBus`` the I2C backend uses, so the backend
runs unchanged against it. Behind each configured address sits a device model:

Pressure regulator (the lab's addressable regulator, 2019 ref [30], "Pressure Regulator Rev. 0"
PIC firmware, as published). The firmware keeps a 32-byte array; a write transfer's first byte
sets the array index and every further byte is stored at the index, which then advances (bytes
past the end are dropped); a read transfer returns the array from the index on, advancing. The
indices the firmware gives a meaning:

== ==================== ===================================================================
16 set point high byte  the 10-bit ADC code >> 2 of the wanted pressure (power-up 127)
17 set point low byte   stored, unused by the firmware
18 desired state        manual mode only: 0 release (vent), 1 hold (power-up), 2 inflate
19 pressure high byte   10-bit ADC code >> 2 (left-justified ADRESH), refreshed by the firmware
20 pressure low byte    the ADC code's low 2 bits in bits 7..6 (ADRESL & 0xC0), bits 5..0 zero
21 half band            half width of the bang-bang dead band, in set point units (power-up 10)
22 operation mode       0 automatic bang-bang, 1 manual valves (power-up 1, manual)
23 only send pressure   nonzero (power-up 1): every read starts at index 19, whatever the
                        index was, so a bare 2-byte read returns the pressure; 0: reads start
                        at the index last written, so any register can be read back
== ==================== ===================================================================

Our reading of the units: one set point unit is four 10-bit ADC codes. The ASDX 030PG sensor
maps 0-30 psi gauge onto 10-90 % of its 5 V supply, read by a 10-bit ADC on the same supply,
so one unit is 4 / 1023 / 0.8 * 30 psi = 0.147 psi and the power-up half band of 10 units is
1.47 psi each side of the set point (the firmware's "2.94 psi" is the full band). Note that
the power-up set point 127 is about 15 psi on an 030PG sensor (the firmware comments assume a
mid-scale zero): it is harmless only because the firmware also powers up in manual hold.

The model hands the registers to the plant's regulator, which runs the bang-bang in Pa: a set
point code c stands for the centre of ADC codes 4c..4c+3, where the firmware's comparison of
``adc >> 2`` with c changes sides; the half band becomes Pa at 0.147 psi a unit. Deviations
from the firmware: codes 0..25 stand for pressures below atmosphere, where the PIC keeps its
vent valve open for good; the plant takes them as 0 Pa and closes the valve once the actuator
is at atmosphere, which changes no pressure. A mode other than 0 or 1 runs neither control
branch on the PIC, freezing the valves; the model closes both. A desired state other than 0-2
leaves the valves as they were, as on the PIC. The firmware's unsigned ``set point - half
band`` wraps when the half band exceeds the set point; the plant's Pa arithmetic does not.
Reads past the array return 0xFF (the PIC would send whatever RAM follows).

Sensor board (skin_firmware/sensor_board, README "The sensor board"): six registers, read from
the index a write's first byte sets; a read that no write preceded starts at 0, and bytes past
the last register read 0xFF. 0-1: the latest capacitive count in instruction cycles (IC), high
byte first, clipped to 0..0xFFFE; 2: status (bit 0 saturated, bit 1 a new count since the last
read of register 1); 3-4: CRC-16/CCITT-FALSE of registers 0-2, high byte first, which tells a
bridge a count from garbage; 5: a measurement sequence number. So a bare 2-byte read returns
the count, as the i2c backend reads it, and a bare 5-byte read the checked count, as the bridge
firmware reads it. A board whose count is NaN (a plant fault) does not answer.
A segment's six boards share one plant sample per instant of plant time: reads while the plant
stands still return the same counts, as boards that have not finished a new measurement would.

Every transfer to an address nobody answers raises OSError(ENXIO), as Linux i2c-dev does for a
NACK in the address phase; while the plant is not responsive (a DeviceSilent fault) every
transfer raises OSError(EREMOTEIO). With a ``clock``, the bus steps the plant to the clock's time
before each transfer, so a device driven in real time sees time pass as hardware does (after a
stall of the host, at most MAX_CATCH_UP of it); without one, whoever owns the plant steps it.
"""

from __future__ import annotations

import binascii
from collections.abc import Callable, Iterable, Sequence
import errno
import math
import os
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from skin_model.config import ExperimentConfig
from skin_model.skin import I2cAddresses
from skin_model.units import PSI
from skin_sim.plant import MAX_CATCH_UP

# Firmware array indices.
REGISTER_COUNT = 32
SETPOINT_HIGH = 16
SETPOINT_LOW = 17
DESIRED_STATE = 18
PRESSURE_HIGH = 19
PRESSURE_LOW = 20
HALF_BAND = 21
OPERATION_MODE = 22
ONLY_SEND_PRESSURE = 23

# Register values.
AUTOMATIC = 0
MANUAL = 1
RELEASE = 0
HOLD = 1
INFLATE = 2
POWER_UP_SETPOINT = 127
POWER_UP_HALF_BAND = 10

# Plant regulator valve bits in manual mode.
FILL_VALVE = 0b01
VENT_VALVE = 0b10
_STATE_VALVES = {RELEASE: VENT_VALVE, HOLD: 0, INFLATE: FILL_VALVE}

# ASDX 030PG on a 10-bit ADC sharing its 5 V supply: code = 1023 * (0.1 + 0.8 * p / 30 psi).
# The device side keeps its own copy of the transfer function on purpose: a scale error in the
# host's conversion must show up in tests against the plant, not cancel against this one.
_ADC_FULL_SCALE = 1023.0
_SENSOR_SPAN = 30.0 * PSI  # Pa
#: Pressure of one set point unit (four ADC codes), Pa.
SETPOINT_UNIT = 4.0 * _SENSOR_SPAN / (0.8 * _ADC_FULL_SCALE)

_UNANSWERED = 0xFF
_BLOCK_MAX = 32  # smbus2's I2C_SMBUS_BLOCK_MAX


def setpoint_pressure(code: int) -> float:
    """Return the gauge pressure (Pa) the firmware regulates to for set point byte ``code``."""
    centre = 4.0 * code + 1.5
    return (centre / _ADC_FULL_SCALE - 0.1) * _SENSOR_SPAN / 0.8


def pressure_bytes(adc: int) -> tuple[int, int]:
    """Split a 10-bit ADC code into the firmware's left-justified (index 19, index 20) pair."""
    return adc >> 2, (adc & 0b11) << 6


class RegulatorLike(Protocol):
    """The part of a plant regulator the firmware model drives."""

    setpoint: float
    half_band: float
    mode: int
    manual_valves: int

    def sensor_adc(self) -> int: ...


class PlantLike(Protocol):
    """The part of a skin_sim Plant the bus reads and drives."""

    @property
    def time(self) -> float: ...

    @property
    def segment_count(self) -> int: ...

    @property
    def responsive(self) -> bool: ...

    def step(self, duration: float) -> None: ...

    def sensor_counts(self, segment: int) -> NDArray[np.float64]: ...

    def regulator(self, segment: int, actuator: int) -> RegulatorLike: ...


class I2cDevice(Protocol):
    """
    A slave on the bus: one write transfer or one read transfer at a time.

    A read transfer is ``begin_read`` (the address phase) and then one ``read_byte`` per byte
    the master clocks out, for a master that does not say in advance how many it wants (the
    bridge firmware on simavr's bus); ``read(length)`` is the two for a block read.
    """

    def write(self, data: bytes) -> None:
        """Take the bytes of one write transfer (raise OSError to NACK)."""

    def begin_read(self) -> None:
        """Start a read transfer (raise OSError to NACK the address)."""

    def read_byte(self) -> int:
        """Return the next byte of the read transfer under way."""

    def peek(self, count: int) -> bytes:
        """Return the next ``count`` bytes ``read_byte`` would give, without taking them."""

    def read(self, length: int) -> bytes:
        """Return the bytes of one read transfer (raise OSError to NACK)."""


class RegulatorFirmware:
    """The regulator's PIC firmware: a 32-byte array with an auto-incrementing index."""

    def __init__(self, regulator: RegulatorLike) -> None:
        self.regulator = regulator
        self.registers = bytearray(REGISTER_COUNT)
        self.index = 0
        self.registers[SETPOINT_HIGH] = POWER_UP_SETPOINT
        self.registers[DESIRED_STATE] = HOLD
        self.registers[HALF_BAND] = POWER_UP_HALF_BAND
        self.registers[OPERATION_MODE] = MANUAL
        self.registers[ONLY_SEND_PRESSURE] = 1
        self._refresh_pressure()
        self._apply()

    def write(self, data: bytes) -> None:
        if not data:
            return
        self.index = data[0]
        for value in data[1:]:
            # The PIC drops bytes aimed past its array and does not advance the index for them.
            if self.index < REGISTER_COUNT:
                self.registers[self.index] = value
                self.index += 1
        # The firmware's main loop rewrites the pressure bytes every pass, overwriting a write.
        self._refresh_pressure()
        if len(data) > 1:
            self._apply()

    def begin_read(self) -> None:
        self._refresh_pressure()
        if self.registers[ONLY_SEND_PRESSURE]:
            self.index = PRESSURE_HIGH

    def read_byte(self) -> int:
        value = self.registers[self.index] if self.index < REGISTER_COUNT else _UNANSWERED
        self.index += 1
        return value

    def peek(self, count: int) -> bytes:
        end = self.index + count
        return bytes(self.registers[self.index : end]).ljust(count, bytes([_UNANSWERED]))

    def read(self, length: int) -> bytes:
        self.begin_read()
        return bytes(self.read_byte() for _ in range(length))

    def _refresh_pressure(self) -> None:
        high, low = pressure_bytes(self.regulator.sensor_adc())
        self.registers[PRESSURE_HIGH] = high
        self.registers[PRESSURE_LOW] = low

    def _apply(self) -> None:
        """Hand the control registers to the plant regulator, as the firmware's loop would."""
        regulator = self.regulator
        # Below-atmosphere codes vent to 0 Pa either way; the plant takes only gauge set points.
        regulator.setpoint = max(setpoint_pressure(self.registers[SETPOINT_HIGH]), 0.0)
        regulator.half_band = self.registers[HALF_BAND] * SETPOINT_UNIT
        mode = self.registers[OPERATION_MODE]
        if mode == AUTOMATIC:
            regulator.mode = AUTOMATIC
            return
        state = self.registers[DESIRED_STATE] if mode == MANUAL else HOLD
        regulator.mode = MANUAL
        if state in _STATE_VALVES:
            regulator.manual_valves = _STATE_VALVES[state]


class SegmentSampler:
    """One sample of a segment's six counts per instant of plant time, shared by its boards."""

    def __init__(self, plant: PlantLike, segment: int) -> None:
        self.plant = plant
        self.segment = segment
        #: Samples taken so far: a board's measurement sequence number.
        self.samples = 0
        self._time = math.nan
        self._counts: NDArray[np.float64] | None = None

    def counts(self) -> NDArray[np.float64]:
        now = self.plant.time
        # Each plant read draws fresh noise; boards measure at their own pace, not per read.
        if self._counts is None or now != self._time:
            self._counts = self.plant.sensor_counts(self.segment)
            self._time = now
            self.samples += 1
        return self._counts


#: The board's registers: count (2), status, check (2), sequence.
BOARD_REGISTERS = 6
COUNT_SATURATED = 0xFFFE
BOARD_SATURATED = 0x01
BOARD_FRESH = 0x02


class SensorBoard:
    """A capacitive sensor board: its six registers from an index, the count checked by a CRC."""

    def __init__(self, sampler: SegmentSampler, sensor: int) -> None:
        self.sampler = sampler
        self.sensor = sensor
        self.index = 0
        self._snapshot = b''
        self._position = 0
        self._read_sample = -1

    def write(self, data: bytes) -> None:
        # Nothing is writable: the first byte sets the index, later bytes are ignored.
        if data:
            self.index = data[0]

    def begin_read(self) -> None:
        count = float(self.sampler.counts()[self.sensor])
        if math.isnan(count):
            raise OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))
        value = int(min(max(round(count), 0), COUNT_SATURATED))
        status = BOARD_SATURATED if value == COUNT_SATURATED else 0
        if self.sampler.samples != self._read_sample:
            status |= BOARD_FRESH
        checked = value.to_bytes(2, 'big') + bytes([status])
        check = binascii.crc_hqx(checked, 0xFFFF).to_bytes(2, 'big')
        self._snapshot = checked + check + bytes([self.sampler.samples & 0xFF])
        self._position = self.index
        # The board's firmware starts the next bare read at the count again.
        self.index = 0

    def read_byte(self) -> int:
        position = self._position
        self._position += 1
        if position == 1:
            self._read_sample = self.sampler.samples
        return self._snapshot[position] if position < BOARD_REGISTERS else _UNANSWERED

    def peek(self, count: int) -> bytes:
        start = self._position
        return self._snapshot[start : start + count].ljust(count, bytes([_UNANSWERED]))

    def read(self, length: int) -> bytes:
        self.begin_read()
        return bytes(self.read_byte() for _ in range(length))


def _byte(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFF:
        raise ValueError(f'{name} must be an integer byte 0..255, got {value!r}')
    return value


class SimulatedI2cBus:
    """An I2C bus with a plant's regulators and sensor boards at their configured addresses."""

    def __init__(
        self,
        plant: PlantLike,
        addresses_per_segment: Sequence[I2cAddresses],
        clock: Callable[[], float] | None = None,
    ) -> None:
        if len(addresses_per_segment) != plant.segment_count:
            raise ValueError(
                f'{len(addresses_per_segment)} address sets for a plant of '
                f'{plant.segment_count} segments'
            )
        self.plant = plant
        self.devices: dict[int, I2cDevice] = {}
        for segment, addresses in enumerate(addresses_per_segment):
            sampler = SegmentSampler(plant, segment)
            for sensor, address in enumerate(addresses.sensors):
                self._attach(address, SensorBoard(sampler, sensor))
            for actuator, address in enumerate(addresses.regulators):
                self._attach(address, RegulatorFirmware(plant.regulator(segment, actuator)))
        self.transfers = 0
        self._clock = clock
        self._time = clock() if clock is not None else 0.0
        self._closed = False

    @classmethod
    def for_experiment(
        cls,
        plant: PlantLike,
        experiment: ExperimentConfig,
        clock: Callable[[], float] | None = None,
    ) -> SimulatedI2cBus:
        """
        Put each segment's devices at the addresses its skin configuration names.

        Every new bus is a power-up of its devices: the regulators start in manual hold.
        """
        addresses = []
        for segment in experiment.segments:
            if segment.skin.i2c is None:
                raise ValueError(
                    f'{experiment.source}: segment {segment.name!r} (skin {segment.skin.name!r}) '
                    'has no i2c addresses'
                )
            addresses.append(segment.skin.i2c)
        return cls(plant, addresses, clock)

    def _attach(self, address: int, device: I2cDevice) -> None:
        if address in self.devices:
            raise ValueError(f'two devices at i2c address {address:#04x}')
        self.devices[address] = device

    def device(self, address: int) -> I2cDevice:
        """
        Start a transfer: advance the plant, then find who acknowledges ``address``.

        Raises OSError as a NACK would: ENXIO when nobody is at the address, EREMOTEIO while
        the plant is not responsive, EBADF once the bus is closed.
        """
        if self._closed:
            raise OSError(errno.EBADF, 'i2c bus is closed')
        if self._clock is not None:
            now = self._clock()
            if now > self._time:
                self.plant.step(min(now - self._time, MAX_CATCH_UP))
                self._time = now
        self.transfers += 1
        if not self.plant.responsive:
            raise OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))
        device = self.devices.get(address)
        if device is None:
            raise OSError(errno.ENXIO, os.strerror(errno.ENXIO))
        return device

    def _write(self, address: int, register: int, data: Iterable[int]) -> None:
        payload = bytes([_byte('register', register), *(_byte('data', v) for v in data)])
        self.device(address).write(payload)

    def _read(self, address: int, register: int, length: int) -> bytes:
        command = bytes([_byte('register', register)])
        if not 1 <= length <= _BLOCK_MAX:
            raise ValueError(f'block length must be 1..{_BLOCK_MAX}, got {length}')
        device = self.device(address)
        # One combined transfer: the command byte, a repeated start, then the read.
        device.write(command)
        return device.read(length)

    def write_byte_data(
        self, i2c_addr: int, register: int, value: int, force: bool | None = None
    ) -> None:
        """Write ``value`` to ``register`` (SMBus write byte data)."""
        self._write(i2c_addr, register, (value,))

    def write_i2c_block_data(
        self, i2c_addr: int, register: int, data: Sequence[int], force: bool | None = None
    ) -> None:
        """Write ``data`` from ``register`` on (I2C block write)."""
        if len(data) > _BLOCK_MAX:
            raise ValueError(f'data length cannot exceed {_BLOCK_MAX} bytes')
        self._write(i2c_addr, register, data)

    def read_byte_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int:
        """Read one byte from ``register`` (SMBus read byte data)."""
        return self._read(i2c_addr, register, 1)[0]

    def read_i2c_block_data(
        self, i2c_addr: int, register: int, length: int, force: bool | None = None
    ) -> list[int]:
        """Read ``length`` bytes from ``register`` on (I2C block read)."""
        return list(self._read(i2c_addr, register, length))

    def close(self) -> None:
        """Release the bus; later transfers fail as on a closed file descriptor."""
        self._closed = True
