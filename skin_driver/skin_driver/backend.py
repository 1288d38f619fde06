"""The one small interface every device backend (sim, serial, i2c) implements for the driver."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

#: Four gauge pressures in Pa, actuators 1..4 of one segment.
Pressures = tuple[float, float, float, float]
VENTED: Pressures = (0.0, 0.0, 0.0, 0.0)


class DeviceError(Exception):
    """The device is absent, stopped answering or faulted; the driver vents and retries."""


@dataclass(frozen=True)
class SegmentReading:
    """What the device reports for one segment in one cycle."""

    #: Six readings [v1, v2, v3, v4, h1, h2] in instruction cycles; NaN where a board failed.
    counts: tuple[float, ...]
    #: Four measured gauge pressures in Pa, as the regulators' sensors report them.
    pressures: tuple[float, ...]
    #: True (kappa_x, kappa_y) in 1/m; only a simulated device knows it.
    true_curvature: tuple[float, float] | None = None


@dataclass(frozen=True)
class Reading:
    #: Device-side time of the sample in s (simulated time for sim; host monotonic otherwise).
    stamp: float
    segments: tuple[SegmentReading, ...]


class Backend(Protocol):
    """
    A device serving every segment of one stack.

    The driver calls ``cycle`` once per period with set points it has already bounded to
    ``[0, max_pressure]``; a backend never sees an unchecked command. Any failure to talk to the
    device raises DeviceError, after which the driver calls ``close`` and later ``open`` again.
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

    def counters(self) -> Mapping[str, int]:
        """Error counters for diagnostics (frames dropped, CRC errors, reconnects, ...)."""
