"""
Actuator safety of the driver: command validation, per-segment watchdog, estop latch, bounds.

This is the one place between any publisher and the hardware, so it is deliberately strict: a
command that is malformed or out of range is refused whole (and counted), never repaired; the last
valid command stays until the watchdog vents the segment. Whatever happens, every set point that
leaves here lies in [0, max_pressure].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import threading

from skin_model.pressures import clamp_pressures, Pressures, VENTED


@dataclass
class SegmentSafety:
    command: Pressures = VENTED
    received_at: float | None = None  # monotonic s of the last valid command
    accepted: int = 0
    rejected: int = 0
    timeouts: int = 0
    timed_out: bool = False
    last_rejection: str = ''


class CommandGate:
    """Thread-safe: subscriptions submit from the executor, the device loop reads set points."""

    def __init__(self, segment_count: int, max_pressure: float, command_timeout: float) -> None:
        if segment_count < 1:
            raise ValueError('segment_count must be >= 1')
        if not (math.isfinite(max_pressure) and max_pressure > 0.0):
            raise ValueError(f'max_pressure must be > 0 Pa, got {max_pressure}')
        if not (math.isfinite(command_timeout) and command_timeout > 0.0):
            raise ValueError(f'command_timeout must be > 0 s, got {command_timeout}')
        self._lock = threading.Lock()
        self._max_pressure = max_pressure
        self.command_timeout = command_timeout
        self.segments = [SegmentSafety() for _ in range(segment_count)]
        self._estopped = False
        self.estops = 0

    @property
    def max_pressure(self) -> float:
        return self._max_pressure

    @max_pressure.setter
    def max_pressure(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'max_pressure must be > 0 Pa, got {value}')
        with self._lock:
            self._max_pressure = value
            # A lowered ceiling applies at once, also to the command being held.
            for segment in self.segments:
                segment.command = clamp_pressures(segment.command, value)

    @property
    def estopped(self) -> bool:
        return self._estopped

    def check(self, values: Sequence[float]) -> str | None:
        """Return why ``values`` is not an acceptable command, or None when it is."""
        if len(values) != 4:
            return f'pressure/command must have 4 values [p1, p2, p3, p4] in Pa, got {len(values)}'
        for index, value in enumerate(values):
            if not math.isfinite(value):
                return f'pressure/command[{index}] must be finite (Pa), got {value}'
            if value < 0.0:
                return f'pressure/command[{index}] = {value:g} Pa is negative (gauge, >= 0 Pa)'
            if value > self._max_pressure:
                return (f'pressure/command[{index}] = {value:g} Pa exceeds max_pressure '
                        f'{self._max_pressure:g} Pa')
        return None

    def submit(self, segment: int, values: Sequence[float], now: float) -> str | None:
        """Take a command for ``segment``; return the rejection reason, or None if accepted."""
        with self._lock:
            state = self.segments[segment]
            reason = self.check(values)
            if reason is not None:
                state.rejected += 1
                state.last_rejection = reason
                return reason
            state.command = (float(values[0]), float(values[1]), float(values[2]),
                             float(values[3]))
            state.received_at = now
            state.accepted += 1
            state.timed_out = False
            return None

    def setpoints(self, now: float) -> list[Pressures]:
        """Set points to send now: vented under estop or when a segment's commands stopped."""
        with self._lock:
            out = []
            for state in self.segments:
                if self._estopped or state.received_at is None:
                    out.append(VENTED)
                    continue
                if now - state.received_at > self.command_timeout:
                    if not state.timed_out:
                        state.timed_out = True
                        state.timeouts += 1
                    state.command = VENTED
                    out.append(VENTED)
                    continue
                out.append(clamp_pressures(state.command, self._max_pressure))
            return out

    def estop(self) -> None:
        """Vent everything and latch: commands are ignored until reset()."""
        with self._lock:
            self._estopped = True
            self.estops += 1
            for state in self.segments:
                state.command = VENTED
                state.received_at = None

    def reset(self) -> None:
        """Release the estop latch; segments stay vented until a fresh command arrives."""
        with self._lock:
            self._estopped = False
            for state in self.segments:
                state.command = VENTED
                state.received_at = None
                state.timed_out = False

    def vent_all(self) -> None:
        """Forget every held command (after a device fault): segments wait for fresh commands."""
        with self._lock:
            for state in self.segments:
                state.command = VENTED
                state.received_at = None
