"""
The i2c backend: the skin's regulators and sensor boards straight on a Linux I2C bus (smbus2).

Each segment's skin configuration names the 7-bit addresses of its four pressure regulators and
six sensor boards (SkinSpec.i2c); one bus serves the whole stack, so addresses must be distinct
across segments. The register map spoken to the regulators is that of the lab's addressable
regulator firmware (docs/design.md §5, 2019 ref [30]):

== ==================== ==================================================================
16 set point high byte  written every cycle: the wanted pressure as a 10-bit ADC code >> 2
18 desired state        manual mode only: 0 release (vent), 1 hold, 2 inflate
19 pressure high byte   read every cycle with 20: the 10-bit ADC code, left-justified,
20 pressure low byte    code = (byte 19 << 2) | (byte 20 >> 6)
21 half band            written on open: half the bang-bang dead band, in set point units
22 operation mode       0 automatic bang-bang, 1 manual; written on open, after venting
23 only send pressure   left as found: pressure reads name index 19 and work either way
== ==================== ==================================================================

A sensor board answers a 2-byte read from index 0 with its count in instruction cycles, high byte
first (its other registers, a status, a sequence number and a check, are the bridge firmware's).

Resolution: the regulator's ASDX 030PG sensor spans 0-30 psi over 10-90 % of the 10-bit ADC's
range, and the set point register keeps only the high 8 of those 10 bits, so one set point unit
is 0.147 psi (1011 Pa): a command lands on the nearest unit, up to 0.073 psi away, and the
highest unit is the one at or below ``max_pressure`` (24.90 psi for 25 psi). On top of that the
firmware holds anywhere inside its dead band, +/- half band units (1.47 psi at the power-up
10), so the pressure a regulator settles at differs from the command by up to about 1.5 psi;
a smaller ``half_band`` narrows that at the cost of valve chatter. Read-back pressures have the
full 10-bit resolution, 0.037 psi.

Safety: every set point is checked again here (finite, inside [0, max_pressure]) before any
byte goes out, and the byte written never exceeds the code of ``max_pressure``. ``vent`` writes
set point 0 (below atmosphere: the firmware keeps releasing) and then switches each regulator to
manual release, which opens the vent valve whatever its pressure sensor says; the next cycle
returns it to automatic. Because a regulator that browns out restarts in manual hold, deaf to
set points, one regulator per cycle is told again to run automatically, round robin.

What the backend tells the driver besides the readings: ``applied`` is the pressure of each set
point byte written (a byte below atmosphere, as for a 0 Pa command, vents: 0 Pa). The conditions
are the ones the bus lets it tell honestly: SENSOR_FAULT when a board's read failed (its count is
NaN), REGULATOR_FAULT when a regulator's read-back is no pressure at all (its ADC code at a rail,
0 or 1023, where a disconnected or shorted sensor reads and no pressure of a 30 psi rig does, or
a low byte whose bits 5..0, always zero from the firmware, are not). A regulator that does not
answer raises DeviceError instead. Nothing here clamps (a set point above ``max_pressure`` is
refused) and a bare bus has no device watchdog: ``limits()`` is the sensor span alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import errno
import math
import time
from typing import Protocol

from skin_driver.backend import Condition, DeviceError, DeviceLimits, Reading, SegmentReading
from skin_model.config import ConfigError, ExperimentConfig
from skin_model.pressures import clamp_pressures, Pressures
from skin_model.skin import I2cAddresses
from skin_model.units import PSI

SETPOINT_HIGH = 16
DESIRED_STATE = 18
PRESSURE_HIGH = 19
HALF_BAND = 21
OPERATION_MODE = 22
AUTOMATIC = 0
MANUAL = 1
RELEASE = 0
#: The firmware's power-up half band, set point units (1.47 psi each side).
DEFAULT_HALF_BAND = 10
#: Command byte sent ahead of a sensor board read; the boards ignore it.
SENSOR_COMMAND = 0

ADC_FULL_SCALE = 1023
SETPOINT_MAX = 0xFF
#: ASDX 030PG: 0-30 psi gauge over 10-90 % of the supply, Pa.
SENSOR_SPAN = 30.0 * PSI
SENSOR_LOW = 0.1
SENSOR_GAIN = 0.8
#: One set point unit (four 10-bit ADC codes), Pa.
SETPOINT_UNIT = 4.0 * SENSOR_SPAN / (SENSOR_GAIN * ADC_FULL_SCALE)

# errno values after which the adapter itself is gone, whichever device was addressed.
_BUS_LOST = frozenset({errno.ENODEV, errno.EBADF, errno.ESHUTDOWN})


def pa_to_adc(pressure: float) -> float:
    """Return the ASDX 030PG's output for gauge ``pressure`` (Pa) as a continuous 10-bit code."""
    return ADC_FULL_SCALE * (SENSOR_LOW + SENSOR_GAIN * pressure / SENSOR_SPAN)


def adc_to_pa(adc: float) -> float:
    """Return the gauge pressure (Pa) at 10-bit ADC code ``adc`` (inverse of pa_to_adc)."""
    return (adc / ADC_FULL_SCALE - SENSOR_LOW) * SENSOR_SPAN / SENSOR_GAIN


def setpoint_to_pa(code: int) -> float:
    """
    Return the pressure (Pa) set point byte ``code`` stands for.

    The firmware compares ``adc >> 2`` with the byte, so a byte covers ADC codes 4c..4c+3 and
    stands for their centre.
    """
    return adc_to_pa(4.0 * code + 1.5)


def max_setpoint_code(max_pressure: float) -> int:
    """Return the highest set point byte whose pressure does not exceed ``max_pressure`` (Pa)."""
    code = math.floor((pa_to_adc(max_pressure) - 1.5) / 4.0)
    # Guard the floor against rounding at an exact boundary.
    if code >= 0 and setpoint_to_pa(code) > max_pressure:
        code -= 1
    return min(max(code, 0), SETPOINT_MAX)


def setpoint_code(pressure: float, ceiling: int = SETPOINT_MAX) -> int:
    """Return the set point byte nearest ``pressure`` (Pa), bounded to ``[0, ceiling]``."""
    if not math.isfinite(pressure):
        raise ValueError(f'set point must be finite, got {pressure} Pa')
    code = round((pa_to_adc(pressure) - 1.5) / 4.0)
    return min(max(code, 0), ceiling, SETPOINT_MAX)


def decode_pressure(data: Sequence[int]) -> int:
    """Return the 10-bit ADC code from the regulator's (index 19, index 20) bytes."""
    return (data[0] << 2) | (data[1] >> 6)


def sensor_railed(adc: float) -> bool:
    """
    Return True when a regulator's sensor reading (10-bit ADC code) lies at or past a rail.

    Over the rig's pressures (gauge, at most a 30 psi supply) the ASDX 030PG reads codes 102 to
    921; 0 and 1023 (-3.75 and 33.75 psi) are where a disconnected, shorted or unpowered sensor
    reads, so such a reading is a regulator fault, not a pressure. NaN is railed too.
    """
    return not 0.5 < adc < ADC_FULL_SCALE - 0.5


def decode_count(data: Sequence[int]) -> int:
    """Return a sensor board's count (IC) from its two bytes, high byte first."""
    return (data[0] << 8) | data[1]


class I2cBus(Protocol):
    """The part of smbus2.SMBus the backend uses (SimulatedI2cBus implements it too)."""

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]: ...

    def close(self) -> None: ...


def smbus_factory(bus: int | str) -> Callable[[], I2cBus]:
    """Return a factory opening ``smbus2.SMBus(bus)``: a bus number or a /dev/i2c-N path."""

    def open_bus() -> I2cBus:
        import smbus2  # only hardware needs it; tests and sim run on SimulatedI2cBus

        opened: I2cBus = smbus2.SMBus(bus)
        return opened

    return open_bus


def segment_addresses(experiment: ExperimentConfig) -> tuple[I2cAddresses, ...]:
    """Return each segment's I2C addresses; a missing or shared address is a ConfigError."""
    out = []
    owner: dict[int, str] = {}
    for index, segment in enumerate(experiment.segments):
        addresses = segment.skin.i2c
        if addresses is None:
            raise ConfigError(
                experiment.source,
                f'segments[{index}].skin.i2c',
                f'segment {segment.name!r} (skin {segment.skin.name!r}) has no i2c addresses, '
                'which the i2c backend needs',
            )
        for address in (*addresses.sensors, *addresses.regulators):
            if address in owner:
                raise ConfigError(
                    experiment.source,
                    f'segments[{index}].skin.i2c',
                    f'address {address:#04x} of segment {segment.name!r} is already used by '
                    f'segment {owner[address]!r} on the same bus',
                )
            owner[address] = segment.name
        out.append(addresses)
    return tuple(out)


@dataclass
class _Counters:
    transfers: int = 0
    opens: int = 0
    open_errors: int = 0
    regulator_errors: int = 0
    sensor_errors: int = 0
    bus_errors: int = 0


class I2cBackend:
    """Regulators and sensor boards of every segment on one I2C bus."""

    name = 'i2c'

    def __init__(
        self,
        experiment: ExperimentConfig,
        bus_factory: Callable[[], I2cBus],
        max_pressure: float,
        *,
        half_band: int = DEFAULT_HALF_BAND,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not math.isfinite(max_pressure) or max_pressure <= 0.0:
            raise ValueError(f'max_pressure must be finite and > 0 Pa, got {max_pressure}')
        if isinstance(half_band, bool) or not isinstance(half_band, int):
            raise ValueError(f'half_band must be an integer, got {half_band!r}')
        if not 1 <= half_band <= SETPOINT_MAX:
            raise ValueError(f'half_band must be 1..255 set point units, got {half_band}')
        self.addresses = segment_addresses(experiment)
        self.segment_names = tuple(s.name for s in experiment.segments)
        self.segment_count = len(self.addresses)
        self.max_pressure = float(max_pressure)
        self.max_code = max_setpoint_code(self.max_pressure)
        self.half_band = half_band
        self._bus_factory = bus_factory
        self._clock = clock
        self._bus: I2cBus | None = None
        # Regulators known to run automatically; vent() and open() change the set.
        self._automatic: set[int] = set()
        self._refresh = 0
        self._counters = _Counters()

    # Backend protocol.

    def open(self) -> None:
        """Open the bus, vent every regulator, then switch each to automatic control."""
        self.close()
        self._counters.opens += 1
        try:
            self._bus = self._bus_factory()
        except OSError as error:
            self._counters.open_errors += 1
            raise DeviceError(f'cannot open the i2c bus: {error}') from error
        try:
            for segment, addresses in enumerate(self.addresses):
                for actuator, address in enumerate(addresses.regulators):
                    # Set point before mode: the firmware powers up with set point 127, about
                    # 15 psi on this sensor, and would inflate to it on going automatic.
                    self._write_regulator(segment, actuator, SETPOINT_HIGH, 0)
                    self._write_regulator(segment, actuator, HALF_BAND, self.half_band)
                    self._write_regulator(segment, actuator, OPERATION_MODE, AUTOMATIC)
                    self._automatic.add(address)
        except DeviceError:
            self.close()
            raise

    def close(self) -> None:
        """Release the bus; best effort, never raises."""
        bus, self._bus = self._bus, None
        self._automatic.clear()
        if bus is not None:
            try:
                bus.close()
            except OSError:
                pass  # the adapter may already be gone; nothing is left to release

    def cycle(self, setpoints: Sequence[Pressures], period: float) -> Reading:
        """
        Write every set point, read back each regulator's pressure and each sensor's count.

        ``period`` is not used: on a bus, time passes by itself between cycles.
        """
        codes = self._codes(setpoints)
        self._open_bus()
        for segment, addresses in enumerate(self.addresses):
            for actuator, address in enumerate(addresses.regulators):
                self._write_regulator(segment, actuator, SETPOINT_HIGH, codes[segment][actuator])
                if address not in self._automatic:
                    self._write_regulator(segment, actuator, OPERATION_MODE, AUTOMATIC)
                    self._automatic.add(address)
        self._reassert_automatic()
        conditions: set[Condition] = set()
        segments = []
        for segment, addresses in enumerate(self.addresses):
            pressures = []
            for actuator in range(len(addresses.regulators)):
                data = self._read_regulator(segment, actuator)
                adc = decode_pressure(data)
                if data[1] & 0x3F or sensor_railed(adc):
                    conditions.add(Condition.REGULATOR_FAULT)
                pressures.append(adc_to_pa(adc))
            counts = tuple(self._read_sensor(address) for address in addresses.sensors)
            if any(math.isnan(c) for c in counts):
                conditions.add(Condition.SENSOR_FAULT)
            # A byte below atmosphere vents for good: the regulator then holds 0 Pa gauge.
            applied = clamp_pressures(
                [setpoint_to_pa(code) for code in codes[segment]], self.max_pressure
            )
            segments.append(
                SegmentReading(counts=counts, pressures=tuple(pressures), applied=applied)
            )
        return Reading(
            stamp=self._clock(), segments=tuple(segments), conditions=frozenset(conditions)
        )

    def vent(self) -> None:
        """Set point 0 and manual release on every regulator; best effort, never raises."""
        bus, temporary = self._bus, False
        if bus is None:
            # Venting matters most when the bus was lost: try a fresh handle once.
            try:
                bus = self._bus_factory()
            except OSError:
                self._counters.open_errors += 1
                return
            temporary = True
        self._automatic.clear()
        for addresses in self.addresses:
            for address in addresses.regulators:
                for register, value in (
                    (SETPOINT_HIGH, 0),
                    (DESIRED_STATE, RELEASE),
                    (OPERATION_MODE, MANUAL),
                ):
                    self._counters.transfers += 1
                    try:
                        bus.write_byte_data(address, register, value)
                    except OSError:
                        self._counters.regulator_errors += 1
                        break  # this regulator is not answering; try the next one
        if temporary:
            try:
                bus.close()
            except OSError:
                pass

    def limits(self) -> DeviceLimits:
        """Return the regulators' 0-30 psi sensor span; a bare bus has no device watchdog."""
        return DeviceLimits(max_pressure=SENSOR_SPAN)

    def counters(self) -> Mapping[str, int]:
        """Transfers attempted and failures by kind, since construction."""
        return dict(vars(self._counters))

    # Transfers.

    def _codes(self, setpoints: Sequence[Pressures]) -> list[list[int]]:
        """Check every set point (the driver already has: this is defence in depth) and encode."""
        if len(setpoints) != self.segment_count:
            raise ValueError(
                f'expected set points for {self.segment_count} segments, got {len(setpoints)}'
            )
        codes = []
        for name, addresses, pressures in zip(
            self.segment_names, self.addresses, setpoints, strict=True
        ):
            if len(pressures) != len(addresses.regulators):
                raise ValueError(f'{name}: expected 4 set points, got {len(pressures)}')
            row = []
            for actuator, pressure in enumerate(pressures):
                value = float(pressure)
                if not math.isfinite(value) or not 0.0 <= value <= self.max_pressure:
                    raise ValueError(
                        f'{name} a{actuator + 1}: set point {value} Pa is outside '
                        f'[0, {self.max_pressure}] Pa'
                    )
                row.append(setpoint_code(value, self.max_code))
            codes.append(row)
        return codes

    def _reassert_automatic(self) -> None:
        regulators = [
            (segment, actuator)
            for segment, addresses in enumerate(self.addresses)
            for actuator in range(len(addresses.regulators))
        ]
        segment, actuator = regulators[self._refresh % len(regulators)]
        self._refresh += 1
        self._write_regulator(segment, actuator, OPERATION_MODE, AUTOMATIC)

    def _open_bus(self) -> I2cBus:
        if self._bus is None:
            raise DeviceError('the i2c bus is not open')
        return self._bus

    def _regulator_error(self, segment: int, actuator: int, error: OSError) -> DeviceError:
        address = self.addresses[segment].regulators[actuator]
        self._counters.regulator_errors += 1
        if error.errno in _BUS_LOST:
            self._counters.bus_errors += 1
        return DeviceError(
            f'{self.segment_names[segment]} regulator a{actuator + 1} at {address:#04x}: '
            f'{error.strerror or error}'
        )

    def _write_regulator(self, segment: int, actuator: int, register: int, value: int) -> None:
        bus = self._open_bus()
        address = self.addresses[segment].regulators[actuator]
        self._counters.transfers += 1
        try:
            bus.write_byte_data(address, register, value)
        except OSError as error:
            raise self._regulator_error(segment, actuator, error) from error

    def _read_regulator(self, segment: int, actuator: int) -> list[int]:
        bus = self._open_bus()
        address = self.addresses[segment].regulators[actuator]
        self._counters.transfers += 1
        try:
            data = bus.read_i2c_block_data(address, PRESSURE_HIGH, 2)
        except OSError as error:
            raise self._regulator_error(segment, actuator, error) from error
        if len(data) != 2:
            self._counters.regulator_errors += 1
            raise DeviceError(f'regulator at {address:#04x} returned {len(data)} bytes, not 2')
        return data

    def _read_sensor(self, address: int) -> float:
        bus = self._open_bus()
        self._counters.transfers += 1
        try:
            data = bus.read_i2c_block_data(address, SENSOR_COMMAND, 2)
        except OSError as error:
            if error.errno in _BUS_LOST:
                self._counters.bus_errors += 1
                raise DeviceError(
                    f'i2c bus lost reading sensor {address:#04x}: {error}'
                ) from error
            # One board not answering costs its reading, not the cycle.
            self._counters.sensor_errors += 1
            return math.nan
        if len(data) != 2:
            self._counters.sensor_errors += 1
            return math.nan
        return float(decode_count(data))
