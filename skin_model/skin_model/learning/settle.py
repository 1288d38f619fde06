"""Settle detection: when a held state has converged, and the curvature it converges to."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.learning.fit import (
    Convergence,
    line_ends,
    remaining_distance,
    window_band,
    window_convergence,
    WindowLines,
)
from skin_model.pressures import Pressures
from skin_model.units import PSI
from skin_model.validation import finite, positive


@dataclass(frozen=True)
class SettleCriteria:
    """
    When a held state has converged: a window's fit, its band and the distance still to go.

    A convergence judgement, not a quiet spell. Over the last ``window`` s each curvature axis
    is fitted by a least-squares line, which gives its slope s and the band, the largest distance
    (1/m) of a sample from the line. A held bend creeps towards its final value first-order (the
    standard-linear-solid creep of soft elastomers), with time constant ``creep_time``; then
    kappa(t) + creep_time kappa'(t) is the final value at any t, so kappa_final = kappa_mean +
    creep_time s (the line at the window's centre, where its slope is the curve's), and the bend
    is still |kappa_final - kappa_last| from it, kappa_last the line at the last sample. Settled
    when

    - every measured pressure stays within ``pressure_tolerance`` of its command and changes
      slower than ``pressure_rate``;
    - the band is within ``band`` (no transient, oscillation or jump left in the window; why:
      docs/decisions.md#settle-band);
    - the remaining distance is within ``tolerance`` of |kappa_final|, or within ``floor`` 1/m
      (a segment at rest, or barely bent).

    The settled curvature is kappa_final: the creep still to come is extrapolated, not waited for
    (2 s creep would cost seconds per step). The tolerance bounds what is extrapolated, so with
    creep_time wrong by a factor of 2 the value is off by at most half of it; while the faster
    part of the response (damping, the regulator's fill) still moves, the slope and the remaining
    distance are larger and the step waits. The extrapolation's own noise is creep_time times the
    slope's standard error, which a longer window lowers.
    """

    window: float = 0.3  # s
    creep_time: float = 2.0  # s, first-order creep time constant of the bend
    tolerance: float = 0.03  # of |kappa_final|, largest remaining distance accepted
    floor: float = 0.02  # 1/m, a remaining distance below this is accepted at any bend
    band: float = 0.1  # 1/m, largest distance of a sample from the window's line
    #: The regulator's bang-bang holds within its half band, 1.47 psi at power-up (docs/design.md
    #: §5).
    pressure_tolerance: float = 2.0 * PSI  # Pa
    pressure_rate: float = 2.0 * PSI  # Pa per s
    min_samples: int = 5

    def __post_init__(self) -> None:
        positive('window', self.window, 's')
        positive('creep_time', self.creep_time, 's')
        positive('tolerance', self.tolerance, '(of the final curvature)')
        positive('floor', self.floor, '1/m')
        positive('band', self.band, '1/m')
        positive('pressure_tolerance', self.pressure_tolerance, 'Pa')
        positive('pressure_rate', self.pressure_rate, 'Pa/s')
        if self.min_samples < 2:
            raise ValueError(f'min_samples must be >= 2 (samples), got {self.min_samples}')


@dataclass(frozen=True)
class Settled:
    """A held state once settled: the curvature it converges to and the measured pressures."""

    kappa_x: float  # 1/m, final (creep extrapolated)
    kappa_y: float  # 1/m
    pressures: Pressures  # Pa, measured, window means
    #: 1/m: how far the bend still was from kappa when it was judged settled (extrapolated).
    remaining: float = 0.0


class SettleDetector:
    """
    Decide when a commanded state has settled, from curvature and measured pressure streams.

    Feed every curvature (1/m) and measured pressure (Pa) sample with its arrival time; ``settled``
    holds once the last ``window`` s meet SettleCriteria (band, remaining distance, pressures).
    The window only ever holds samples taken after the detector started, so the state before the
    new command cannot pass for settled.
    """

    def __init__(
        self, target: Sequence[float], criteria: SettleCriteria, started_at: float
    ) -> None:
        if len(target) != 4:
            raise ValueError(f'target must have 4 pressures in Pa, got {len(target)}')
        self.target = tuple(finite(f'target[{i}]', p, 'Pa') for i, p in enumerate(target))
        self.criteria = criteria
        self.started_at = finite('started_at', started_at, 's')
        # The windows and their lines, kept as samples come and go (a check is then O(1), but
        # the band): (t, (kappa_x, kappa_y)) and (t, pressures), oldest first.
        self._kappa_lines = WindowLines(self.started_at)
        self._pressure_lines = WindowLines(self.started_at, self.target)
        self._kappa = self._kappa_lines.samples
        self._pressure = self._pressure_lines.samples
        #: |measured - target| (Pa) of each actuator over the window, for the largest.
        self._deviations: tuple[deque[float], ...] = tuple(deque() for _ in range(4))

    def _trim(self, now: float) -> None:
        horizon = now - self.criteria.window
        self._kappa_lines.trim(horizon)
        dropped = self._pressure_lines.trim(horizon)
        if dropped:
            d1, d2, d3, d4 = self._deviations
            for _ in range(dropped):
                d1.popleft()
                d2.popleft()
                d3.popleft()
                d4.popleft()

    def add_curvature(self, stamp: float, kappa_x: float, kappa_y: float) -> None:
        if stamp < self.started_at or not (math.isfinite(kappa_x) and math.isfinite(kappa_y)):
            return
        self._kappa_lines.add(stamp, (kappa_x, kappa_y))
        self._trim(stamp)

    def add_pressures(self, stamp: float, pressures: Sequence[float]) -> None:
        if stamp < self.started_at or len(pressures) != 4:
            return
        values = (pressures[0], pressures[1], pressures[2], pressures[3])
        self._pressure_lines.add(stamp, values)
        d1, d2, d3, d4 = self._deviations
        t1, t2, t3, t4 = self.target
        d1.append(abs(values[0] - t1))
        d2.append(abs(values[1] - t2))
        d3.append(abs(values[2] - t3))
        d4.append(abs(values[3] - t4))
        self._trim(stamp)

    def _covered(self, samples: Sequence[tuple[float, object]]) -> bool:
        """Enough samples spanning most of the window (sample times jitter)."""
        if len(samples) < self.criteria.min_samples:
            return False
        return samples[-1][0] - samples[0][0] >= 0.8 * self.criteria.window

    def convergence(self) -> Convergence | None:
        """Return the window's fit and creep extrapolation (None until the window is covered)."""
        if not self._covered(self._kappa):
            return None
        return window_convergence(self._kappa_lines, self.criteria.creep_time)

    @property
    def settled(self) -> bool:
        """
        Tell whether the state settled, ``problem() == ''``, the cheapest criteria judged first.

        The remaining distance is O(1) from the window's lines and a bend still creeping fails
        on it; the pressures take a pass over four windows' deviations and the band a pass over
        the curvature window, so they come after. problem() names the first criterion not met
        in the documented order.
        """
        if not self._covered(self._kappa):
            return False
        last, final, _ = line_ends(self._kappa_lines, self._kappa[-1][0],
                                    self.criteria.creep_time)
        if remaining_distance(last, final) > self._allowed(math.hypot(*final)):
            return False
        if self.pressure_problem():
            return False
        return not window_band(self._kappa_lines) > self.criteria.band

    def allowed_remaining(self, convergence: Convergence) -> float:
        """Return the largest remaining distance (1/m) accepted for this bend."""
        return self._allowed(convergence.magnitude)

    def _allowed(self, magnitude: float) -> float:
        return max(self.criteria.tolerance * magnitude, self.criteria.floor)

    def pressure_problem(self) -> str:
        """Why the measured pressures are not steady at their commands ('' when they are)."""
        if not self._covered(self._pressure):
            return 'measured pressures not yet steady over the window'
        tolerance = self.criteria.pressure_tolerance
        for index in range(4):
            target = self.target[index]
            deviations = self._deviations[index]
            largest = max(deviations)
            if not largest <= tolerance:  # NaN too: a failed sensor is not within anything
                # The first sample that deviates most (max picks the first of equals).
                worst = self._pressure[deviations.index(largest)][1][index]
                return (
                    f'actuator {index + 1} measured {worst / PSI:.2f} psi, not within '
                    f'{tolerance / PSI:.2f} psi of {target / PSI:.2f} psi'
                )
            rate = abs(self._pressure_lines.slope(index))
            if rate > self.criteria.pressure_rate:
                return (
                    f'actuator {index + 1} pressure still changing at {rate / PSI:.2f} psi/s '
                    f'(threshold {self.criteria.pressure_rate / PSI:.2f} psi/s)'
                )
        return ''

    def problem(self) -> str:
        """Why the step has not settled yet ('' when it has)."""
        pressure = self.pressure_problem()
        if pressure:
            return pressure
        if not self._kappa:
            return 'no curvature received'
        convergence = self.convergence()
        if convergence is None:
            return 'curvature not yet observed over the whole window'
        if convergence.band > self.criteria.band:
            return (
                f"curvature not steady: a sample {convergence.band:.3f} 1/m off the window's "
                f'line (band {self.criteria.band:g} 1/m)'
            )
        allowed = self.allowed_remaining(convergence)
        if convergence.remaining > allowed:
            return (
                f'curvature still converging: {convergence.remaining:.3f} 1/m from its '
                f'extrapolated final {convergence.magnitude:.3f} 1/m, more than {allowed:.3f} 1/m '
                f'(creep_time {self.criteria.creep_time:g} s, tolerance '
                f'{self.criteria.tolerance:.1%})'
            )
        return ''

    def state(self) -> Settled | None:
        """
        Return the curvature the state converges to, and the window's mean pressures.

        Once the window is covered the curvature is the creep extrapolation (Convergence.final);
        before, the mean of what there is. None before any curvature.
        """
        if not self._kappa:
            return None
        convergence = self.convergence()
        if convergence is not None:
            kx, ky = convergence.final
            remaining = convergence.remaining
        else:
            kx, ky = self._kappa_lines.mean(0), self._kappa_lines.mean(1)
            remaining = math.nan
        if self._pressure:
            lines = self._pressure_lines
            pressures: Pressures = (lines.mean(0), lines.mean(1), lines.mean(2), lines.mean(3))
        else:
            pressures = (math.nan, math.nan, math.nan, math.nan)
        return Settled(kx, ky, pressures, remaining)
