"""Faults to inject into the plant, for the reliability tests: sensors, regulators, the device."""

from __future__ import annotations

from dataclasses import dataclass
import math

#: Sensor indices follow sensors/raw: 0..3 = v1..v4, 4..5 = h1, h2. Actuators are 0..3.
SENSOR_COUNT = 6
ACTUATOR_COUNT = 4


def _index(name: str, value: int, count: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count:
        raise ValueError(f'{name} must be an integer in [0, {count - 1}], got {value!r}')


def _segment(value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f'segment must be a non-negative integer, got {value!r}')


@dataclass(frozen=True)
class SensorStuck:
    """The board keeps answering one value: ``counts`` IC, or (None) the last value it gave."""

    segment: int
    sensor: int
    counts: float | None = None

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('sensor', self.sensor, SENSOR_COUNT)
        if self.counts is not None and not math.isfinite(self.counts):
            raise ValueError(f'counts must be finite (IC) or None, got {self.counts}')


@dataclass(frozen=True)
class SensorDead:
    """The board answers 0 IC (a broken sensor lead: the discharge takes no time)."""

    segment: int
    sensor: int

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('sensor', self.sensor, SENSOR_COUNT)


@dataclass(frozen=True)
class SensorNaN:
    """The reading arrives as NaN (a corrupted value); the only way the plant returns NaN."""

    segment: int
    sensor: int

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('sensor', self.sensor, SENSOR_COUNT)


@dataclass(frozen=True)
class SensorDropout:
    """With ``probability`` per reading the board misses its update and repeats its last value."""

    segment: int
    sensor: int
    probability: float

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('sensor', self.sensor, SENSOR_COUNT)
        if not (math.isfinite(self.probability) and 0.0 <= self.probability <= 1.0):
            raise ValueError(f'probability must lie in [0, 1], got {self.probability}')


@dataclass(frozen=True)
class RegulatorLeak:
    """The actuator loses air at ``rate`` Pa/s while above atmospheric pressure."""

    segment: int
    actuator: int
    rate: float  # Pa/s

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('actuator', self.actuator, ACTUATOR_COUNT)
        if not (math.isfinite(self.rate) and self.rate >= 0.0):
            raise ValueError(f'rate must be finite and >= 0 Pa/s, got {self.rate}')


@dataclass(frozen=True)
class RegulatorStuck:
    """The regulator's valves stay as they are now, open or closed, whatever it is told."""

    segment: int
    actuator: int

    def __post_init__(self) -> None:
        _segment(self.segment)
        _index('actuator', self.actuator, ACTUATOR_COUNT)


@dataclass(frozen=True)
class DeviceSilent:
    """The device stops answering (Plant.responsive is False); the physics carries on."""


SensorFault = SensorStuck | SensorDead | SensorNaN | SensorDropout
RegulatorFault = RegulatorLeak | RegulatorStuck
Fault = SensorFault | RegulatorFault | DeviceSilent
