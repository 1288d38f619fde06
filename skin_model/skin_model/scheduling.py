"""When a control period runs: on the curvature sample that makes it due or follows a step."""

from __future__ import annotations

from skin_model.validation import positive

NS_PER_S = 1_000_000_000

#: A reference as the controller takes it: (kappa_x, kappa_y), 1/m.
Reference = tuple[float, float]


class PeriodSchedule:
    """
    The controller's period schedule at ``rate`` Hz (2019 §V-B: 10 Hz), times in integer ns.

    A period runs on the curvature sample that makes it due, so a command follows its sample by
    the processing time and not by a timer's phase: half a period early is on time (samples
    jitter, and the schedule keeps the rate). A periodic check runs a period itself when samples
    come half a period late (samples slower than the rate). The next period is due one period
    after the last; when a period runs more than a period late the schedule restarts from it
    rather than catching up in a burst. ``dt`` of a period is the time since the last one (one
    period for the first); a clock that did not move (a paused bag) runs nothing.

    A step of the reference runs a period on the next sample, due or not: without it a step
    waits up to a period for the grid (at 10 Hz, 0-100 ms, the same lag for every step of a
    profile, by the phase of the reference's clock against the controller's), and that lag was
    most of the tracking error a feedforward leaves. A step is a reference other than the one the
    last period used, where the last two periods used the same one: a profile that moves every
    period (a sine, an interpolated CSV) is taken on the grid, so stepping never raises the rate
    beyond one extra period per step. The extra period leaves the grid as it was.

    Times are integer nanoseconds of the caller's clock (the ROS clock in the node, the bag's
    sample times in a replay), so both compute exactly the same schedule.
    """

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self._last: int | None = None
        self._next_due: int | None = None
        self._used: Reference | None = None  # the last period's reference
        self._held = False  # ... and the one before it used the same

    @property
    def rate(self) -> float:
        return self._rate

    @rate.setter
    def rate(self, value: float) -> None:
        self._rate = positive('rate', value, 'Hz')

    @property
    def period(self) -> float:
        """One period, s."""
        return 1.0 / self._rate

    def reset(self) -> None:
        """Forget the schedule (on enable, after stale curvature): the next sample runs at once."""
        self._last = None
        self._next_due = None
        self._used = None
        self._held = False

    def due(self, now: int, slack: float) -> bool:
        """Tell whether a period is due at ``now`` (ns), ``slack`` s early counting as on time."""
        if self._next_due is None:
            return True
        return (now - self._next_due) * 1e-9 >= -slack

    def steps(self, reference: Reference | None) -> bool:
        """Tell whether ``reference`` is a step: not the last period's, which had held."""
        return self._held and reference is not None and reference != self._used

    def on_sample(self, now: int, reference: Reference | None = None) -> float | None:
        """
        Take a curvature sample at ``now`` (ns) with the ``reference`` the period would use.

        Return the period's dt (s), or None when no period runs. A None reference never steps.
        """
        if not (self.due(now, 0.5 / self._rate) or self.steps(reference)):
            return None
        return self.run(now, reference)

    def on_check(self, now: int, reference: Reference | None = None) -> float | None:
        """Check at ``now`` (ns): run a period when samples are half a period late (its dt, s)."""
        if not self.due(now, -0.5 / self._rate):
            return None
        return self.run(now, reference)

    def run(self, now: int, reference: Reference | None = None) -> float | None:
        """Run a period at ``now`` (ns): return its dt (s), or None when the clock did not move."""
        period = self.period
        dt = period if self._last is None else (now - self._last) * 1e-9
        if dt <= 0.0:
            return None
        self._last = now
        self._held = reference is not None and reference == self._used
        self._used = reference
        due = self._next_due
        if due is None or (now - due) * 1e-9 > period:
            due = now
        elif (due - now) * 1e-9 > 0.5 * period:
            return dt  # a step's extra period: the grid stays as it was
        # As rclpy's Duration(seconds=period) counts it: truncated to whole ns.
        self._next_due = due + int(period * NS_PER_S)
        return dt
