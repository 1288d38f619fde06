"""The one small interface every device backend (sim, serial, i2c) implements for the driver."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import enum
from typing import Protocol

from skin_model.pressures import Pressures


class DeviceError(Exception):
    """The device is absent, stopped answering or faulted; the driver vents and retries."""


class Condition(enum.Enum):
    """Something a device reports about a cycle that the driver must act on (docs/design.md §3)."""

    #: A sensor board did not answer: its count is NaN. Curvature may still be estimated.
    SENSOR_FAULT = 'sensor_fault'
    #: A regulator did not answer or reports a fault: its segment cannot be controlled.
    REGULATOR_FAULT = 'regulator_fault'
    #: The device lowered a set point to its own limit.
    CLAMPED = 'clamped'
    #: The device's own host-silence watchdog vented every actuator since the last cycle.
    WATCHDOG_VENTED = 'watchdog_vented'


@dataclass(frozen=True)
class DeviceLimits:
    """What a device can deliver and measure, and its own safety net."""

    #: Highest gauge pressure the device delivers and measures, Pa (supply, sensor span or the
    #: firmware's limit): an experiment's max_pressure above it is refused.
    max_pressure: float
    #: The device's own watchdog: it vents when the host falls silent this long, s (None = the
    #: device has none and the host's command_timeout is the only one).
    watchdog_timeout: float | None = None


@dataclass(frozen=True)
class SegmentReading:
    """What the device reports for one segment in one cycle."""

    #: Six readings [v1, v2, v3, v4, h1, h2] in instruction cycles; NaN where a board failed.
    counts: tuple[float, ...]
    #: Four measured gauge pressures in Pa, as the regulators' sensors report them.
    pressures: tuple[float, ...]
    #: The four set points the device took this cycle, Pa, after the backend's rounding to the
    #: device's resolution: what was actuated, for pressure/applied.
    applied: Pressures = (0.0, 0.0, 0.0, 0.0)
    #: True (kappa_x, kappa_y) in 1/m; only a simulated device knows it.
    true_curvature: tuple[float, float] | None = None


@dataclass(frozen=True)
class Reading:
    #: Device-side time of the sample in s (simulated time for sim; host monotonic otherwise).
    stamp: float
    segments: tuple[SegmentReading, ...]
    #: Conditions the device reported with this cycle.
    conditions: frozenset[Condition] = field(default_factory=frozenset)


class Backend(Protocol):
    """
    A device serving every segment of one stack.

    The driver calls ``cycle`` once per period with set points it has already bounded to
    ``[0, max_pressure]``; a backend never sees an unchecked command. Any failure to talk to the
    device raises DeviceError, after which the driver calls ``close`` and later ``open`` again.
    Any other exception is a defect the driver also survives: it vents, reports it and reopens.
    """

    name: str
    segment_count: int

    def open(self) -> None:
        """Connect to the device (raises DeviceError when it is not there)."""

    def close(self) -> None:
        """Release the device; best effort, never raises."""

    def cycle(self, setpoints: Sequence[Pressures], period: float) -> Reading:
        """Send a set point per segment, let ``period`` s pass on a simulated device, read back."""

    def vent(self) -> None:
        """Command 0 Pa on every actuator now; best effort, never raises."""

    def limits(self) -> DeviceLimits:
        """Return what the device can do: known before ``open``, maybe stricter after (PONG)."""

    def counters(self) -> Mapping[str, int]:
        """Error counters for diagnostics (frames dropped, CRC errors, reconnects, ...)."""
