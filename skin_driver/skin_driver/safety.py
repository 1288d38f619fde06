"""
Actuator safety of the driver: validation, watchdog, ownership, inhibits, estop, bounds, readings.

This is the one place between any publisher and the hardware, so it is deliberately strict: a
command that is malformed or out of range is refused whole (and counted), never repaired; the last
valid command stays until the watchdog vents the segment. Whatever happens, every set point that
leaves here lies in [0, max_pressure].

A regulator that does not follow its set point (``SetpointTracking``) is a fault of its segment
too: a stuck fill valve would otherwise pressurise an actuator to the supply, beyond
max_pressure, with every set point in bounds.

Ownership (docs/design.md §3: exactly one node commands a segment at a time) is granted here too,
by name: a claim succeeds when the segment is free or already held by the same claimant. A claim is
a lease kept alive by commands: when its holder sends nothing for ``command_timeout`` (it died, or
hung), the watchdog vents the segment and the claim lapses with it, so a killed node never locks
a segment. An estop vents everything and revokes every claim: after the reset nothing actuates
until a node claims again. An inhibit (a device fault on a segment) holds it vented, whatever is
commanded, until the fault clears.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import threading

from skin_driver.backend import Reading, SegmentReading
from skin_model.pressures import clamp_pressures, Pressures, VENTED
from skin_ros.names import PRESSURE_COMMAND

#: Counts a sensor board can report, IC: a u16 whose top value means "did not answer". A board
#: that answers 0 is dead or disconnected, which the estimator names; that stays a reading.
COUNT_RANGE = (0.0, 65535.0)
#: How far outside [0, the device's limit] a measured pressure may read and still be a reading
#: (sensor offset, overshoot), as a fraction of the limit; beyond it the regulator is faulty.
PRESSURE_MARGIN = 0.1
#: A regulator whose measured pressure stays further than this fraction of the device's limit
#: from its set point for TRACKING_TIME s does not follow it (stuck valves, a leak it cannot fill,
#: a broken line); one that reads more than this above max_pressure fails after
#: OVERPRESSURE_TIME. 0.1 of a 30 psi regulator is 3 psi, twice its bang-bang half band.
TRACKING_TOLERANCE = 0.1
#: s of device time: several fill times (0.2 s) of a regulator on the largest step.
TRACKING_TIME = 2.0
#: s of device time above max_pressure: a few vent times (0.1 s), so that max_pressure lowered
#: below a held pressure is not taken for a stuck valve while the regulator vents down to it.
OVERPRESSURE_TIME = 0.5


@dataclass
class SegmentSafety:
    command: Pressures = VENTED
    received_at: float | None = None  # monotonic s of the last valid command
    accepted: int = 0
    rejected: int = 0
    timeouts: int = 0
    timed_out: bool = False
    last_rejection: str = ''
    owner: str = ''  # fully qualified name of the node holding the segment, '' = nobody
    #: Monotonic s of the grant or of the holder's last valid command: the lease runs from here.
    lease_from: float | None = None
    lapses: int = 0  # claims that lapsed because their holder stopped commanding
    inhibited: str = ''  # why the segment is held vented ('' = it is not)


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
        #: Incremented on every change of ownership, so a publisher knows when to publish.
        self.owner_version = 0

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
            return (f'{PRESSURE_COMMAND} must have 4 values [p1, p2, p3, p4] in Pa, got '
                    f'{len(values)}')
        for index, value in enumerate(values):
            if not math.isfinite(value):
                return f'{PRESSURE_COMMAND}[{index}] must be finite (Pa), got {value}'
            if value < 0.0:
                return f'{PRESSURE_COMMAND}[{index}] = {value:g} Pa is negative (gauge, >= 0 Pa)'
            if value > self._max_pressure:
                return (f'{PRESSURE_COMMAND}[{index}] = {value:g} Pa exceeds max_pressure '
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
            if state.owner:
                state.lease_from = now
            state.accepted += 1
            state.timed_out = False
            return None

    def reject(self, segment: int, reason: str) -> None:
        """Count a command refused before it reached ``check`` (its layout, its type)."""
        with self._lock:
            state = self.segments[segment]
            state.rejected += 1
            state.last_rejection = reason

    def setpoints(self, now: float) -> list[Pressures]:
        """Set points to send now: vented under estop, inhibit, or when commands stopped."""
        with self._lock:
            out = []
            for state in self.segments:
                self._expire(state, now)
                if self._estopped or state.inhibited or state.received_at is None:
                    out.append(VENTED)
                else:
                    out.append(clamp_pressures(state.command, self._max_pressure))
            return out

    def _expire(self, state: SegmentSafety, now: float) -> None:
        if state.received_at is not None and now - state.received_at > self.command_timeout:
            if not state.timed_out:
                state.timed_out = True
                state.timeouts += 1
            state.command = VENTED
            state.received_at = None
        if (state.owner and state.lease_from is not None
                and now - state.lease_from > self.command_timeout):
            state.owner = ''
            state.lease_from = None
            state.lapses += 1
            self.owner_version += 1

    def next_deadline(self) -> float | None:
        """Return the earliest monotonic time at which a held command or a claim expires."""
        with self._lock:
            deadlines = []
            for state in self.segments:
                for start in (state.received_at, state.lease_from if state.owner else None):
                    if start is not None:
                        deadlines.append(start + self.command_timeout)
            return min(deadlines) if deadlines else None

    # --- ownership ------------------------------------------------------------------------
    def claim(self, segment: int, claimant: str, now: float) -> tuple[bool, str]:
        """Grant ``segment`` to ``claimant`` if it is free or already theirs; say why not."""
        with self._lock:
            state = self.segments[segment]
            self._expire(state, now)
            if self._estopped:
                return False, 'estop latched: reset it before claiming'
            if state.owner == claimant:
                return True, 'already held'
            if state.owner:
                return False, f'held by {state.owner}'
            state.owner = claimant
            state.lease_from = now
            # The new holder starts from a vented segment, whatever was commanded before.
            state.command = VENTED
            state.received_at = None
            self.owner_version += 1
            return True, 'granted'

    def release(self, segment: int, claimant: str) -> tuple[bool, str]:
        """Take ``segment`` back from its owner ``claimant`` and vent it."""
        with self._lock:
            state = self.segments[segment]
            if state.owner != claimant:
                owner = state.owner or 'nobody'
                return False, f'{claimant} does not hold it (owner: {owner})'
            state.owner = ''
            state.lease_from = None
            state.command = VENTED
            state.received_at = None
            self.owner_version += 1
            return True, 'released'

    def owners(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(state.owner for state in self.segments)

    # --- faults and estop -------------------------------------------------------------------
    def inhibit(self, segment: int, reason: str) -> None:
        """Hold ``segment`` vented while ``reason`` lasts ('' lifts it); its command is dropped."""
        with self._lock:
            state = self.segments[segment]
            if reason and not state.inhibited:
                state.command = VENTED
                state.received_at = None
            state.inhibited = reason

    def estop(self) -> None:
        """Vent everything, revoke every claim and latch: commands are ignored until reset()."""
        with self._lock:
            self._estopped = True
            self.estops += 1
            for state in self.segments:
                state.command = VENTED
                state.received_at = None
                if state.owner:
                    state.owner = ''
                    state.lease_from = None
                    self.owner_version += 1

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


def check_reading(reading: Reading, max_measurable: float) -> tuple[Reading, list[str]]:
    """
    Return ``reading`` with implausible values replaced by NaN, and one problem per segment.

    A count outside the u16 range of a sensor board (or not finite) is a board that did not
    answer; a measured pressure further than PRESSURE_MARGIN outside [0, ``max_measurable``] Pa is
    a regulator whose sensor (or link) is broken: the driver must not trust, or publish, either.
    Problems name segment, sensor or actuator, the value and the plausible range; '' = none.
    """
    low = -PRESSURE_MARGIN * max_measurable
    high = (1.0 + PRESSURE_MARGIN) * max_measurable
    count_low, count_high = COUNT_RANGE
    if all(all(count_low <= c < count_high for c in segment.counts)
           and all(low <= p <= high for p in segment.pressures) for segment in reading.segments):
        # The usual cycle: nothing to replace (NaN fails every comparison, so it goes below).
        return reading, [''] * len(reading.segments)
    segments = []
    problems = []
    for segment in reading.segments:
        counts = tuple(c if count_low <= c < count_high else math.nan for c in segment.counts)
        pressures = []
        problem = ''
        for actuator, value in enumerate(segment.pressures):
            if low <= value <= high:
                pressures.append(value)
                continue
            pressures.append(math.nan)
            if not problem:
                problem = (f'implausible measured pressure on a{actuator + 1}: {value:g} Pa '
                           f'(plausible {low:.0f} to {high:.0f} Pa)')
        problems.append(problem)
        segments.append(SegmentReading(counts, tuple(pressures), segment.applied,
                                       segment.true_curvature))
    return Reading(reading.stamp, tuple(segments), reading.conditions), problems


class SetpointTracking:
    """
    Whether each regulator follows its set point: the measured pressure against what was applied.

    ``check`` is given every reading (after ``check_reading``) and returns one problem per segment
    ('' = none), naming the actuator, both pressures and for how long. A deviation beyond
    ``tolerance`` Pa is a problem once it has lasted ``hold`` s of device time ``now`` (the time
    the driver's cycles have given the device: a simulated plant's own, which falls behind wall
    time when the cycle does; a reading's stamp will not do, as the simulator's clock stands still
    at equilibrium), and after ``overpressure`` s when the measured pressure is also above
    max_pressure by more than ``tolerance``. NaN readings (already refused) are skipped.

    A problem latches until ``reset``: the segment it vents shows nothing wrong any more (a
    leaking or stuck-closed regulator reads 0 Pa at a 0 Pa set point), so it cannot be seen to
    clear. Thread-safe (the device loop checks, the reset service resets).
    """

    def __init__(self, tolerance: float, hold: float = TRACKING_TIME,
                 overpressure: float = OVERPRESSURE_TIME) -> None:
        if not (math.isfinite(tolerance) and tolerance > 0.0):
            raise ValueError(f'tolerance must be > 0 Pa, got {tolerance}')
        if not (math.isfinite(hold) and hold > 0.0 and math.isfinite(overpressure)
                and 0.0 <= overpressure <= hold):
            raise ValueError(f'hold ({hold} s) must be > 0 s and overpressure ({overpressure} s) '
                             'within [0, hold]')
        self.tolerance = tolerance
        self.hold = hold
        self.overpressure = overpressure
        self._lock = threading.Lock()
        self._since: dict[tuple[int, int], float] = {}
        self._latched: dict[int, str] = {}
        self.faults = 0

    def reset(self) -> None:
        """Forget every latched problem and deviation (the reset service: try again)."""
        with self._lock:
            self._since.clear()
            self._latched.clear()

    def check(self, reading: Reading, max_pressure: float, now: float) -> list[str]:
        with self._lock:
            problems = []
            for index, segment in enumerate(reading.segments):
                problem = self._latched.get(index, '')
                for actuator, (measured, applied) in enumerate(
                        zip(segment.pressures, segment.applied, strict=True)):
                    key = (index, actuator)
                    if not (math.isfinite(measured) and math.isfinite(applied)) or \
                            abs(measured - applied) <= self.tolerance:
                        self._since.pop(key, None)
                        continue
                    since = self._since.setdefault(key, now)
                    if problem:
                        continue
                    if measured > max_pressure + self.tolerance and \
                            now - since >= self.overpressure:
                        problem = (f'a{actuator + 1} measured {measured:.0f} Pa, above '
                                   f'max_pressure {max_pressure:.0f} Pa, with its set point at '
                                   f'{applied:.0f} Pa: its regulator does not follow it (stuck?)')
                    elif now - since >= self.hold:
                        problem = (f'a{actuator + 1} does not follow its set point: measured '
                                   f'{measured:.0f} Pa, set {applied:.0f} Pa for '
                                   f'{now - since:.1f} s (a stuck or leaking regulator, or a '
                                   'broken line)')
                if problem and index not in self._latched:
                    self._latched[index] = f'{problem}; latched until reset'
                    self.faults += 1
                problems.append(self._latched.get(index, ''))
            return problems
