"""When a control period runs: on the curvature sample that makes it due, at the control rate."""

from __future__ import annotations

from skin_model.validation import positive

NS_PER_S = 1_000_000_000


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

    Times are integer nanoseconds of the caller's clock (the ROS clock in the node, the bag's
    sample times in a replay), so both compute exactly the same schedule.
    """

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self._last: int | None = None
        self._next_due: int | None = None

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

    def due(self, now: int, slack: float) -> bool:
        """Tell whether a period is due at ``now`` (ns), ``slack`` s early counting as on time."""
        if self._next_due is None:
            return True
        return (now - self._next_due) * 1e-9 >= -slack

    def on_sample(self, now: int) -> float | None:
        """Take a curvature sample at ``now`` (ns); return its period's dt (s), or None."""
        if not self.due(now, 0.5 / self._rate):
            return None
        return self.run(now)

    def on_check(self, now: int) -> float | None:
        """Check at ``now`` (ns): run a period when samples are half a period late (its dt, s)."""
        if not self.due(now, -0.5 / self._rate):
            return None
        return self.run(now)

    def run(self, now: int) -> float | None:
        """Run a period at ``now`` (ns): return its dt (s), or None when the clock did not move."""
        period = self.period
        dt = period if self._last is None else (now - self._last) * 1e-9
        if dt <= 0.0:
            return None
        self._last = now
        due = self._next_due
        if due is None or (now - due) * 1e-9 > period:
            due = now
        # As rclpy's Duration(seconds=period) counts it: truncated to whole ns.
        self._next_due = due + int(period * NS_PER_S)
        return dt
