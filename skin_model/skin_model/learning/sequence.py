"""
The stiffness learning sequence: plan, settle detection, per-step K_b and the result (2019 §V-B).

2019 §V-B: each actuator in turn is pressurised to 15.0, 18.5 and 22.0 psi; at each condition the
settled curvature (the bend the held state converges to, SettleCriteria) gives one K_b = r F /
kappa (2019 Eq 2), F from the actuator's force surface (2019 Eq 3) at the length 2019 Eq 6 gives
it at the measured curvature; the 12 samples are averaged. E = K_b / I (2018 Eq 4) when the
section's second moment is known.

``LearningSequence`` is the whole sequence as a state machine (streams and ticks in, the command
to hold and events out), so the learner node and an offline replay of a bag run the same code.
Everything here is pure: time is the caller's stamp in s.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
import enum
import math
from typing import Protocol

from skin_model.actuator import ForceSurface
from skin_model.defaults import LEARNING_PRESSURES
from skin_model.kinematics import line_lengths, SENSOR_DIRECTIONS
from skin_model.pressures import Pressures, VENTED
from skin_model.skin import MaterialSpec, SegmentSpec
from skin_model.stiffness import (
    bending_stiffness,
    elastic_modulus,
    MIN_CURVATURE,
    sample_statistics,
    SampleStatistics,
)
from skin_model.units import PSI
from skin_model.validation import finite, positive

ACTUATORS = (1, 2, 3, 4)
#: Default longest wait for one step to settle (s).
DEFAULT_SETTLE_TIMEOUT = 3.0
#: Longest settle timeout a goal may ask for (s): beyond it a step is surely stuck.
MAX_SETTLE_TIMEOUT = 60.0
#: Default: the segment is vented when every measured pressure is below this (Pa).
DEFAULT_VENT_PRESSURE = 0.5 * PSI
#: Default: a stream not heard for this long (s) is stale and a running sequence aborts.
DEFAULT_STALE_TIMEOUT = 0.5
#: The curvature of a single-actuator bend must point within 45 degrees of the direction that
#: actuator bends the segment (2019 Eq 7); otherwise actuator or sensor numbering is wrong.
MIN_ALIGNMENT = math.cos(math.radians(45.0))


class GoalError(ValueError):
    """A learning goal that must be refused; the message names the field and the unit."""


@dataclass(frozen=True)
class Step:
    index: int  # 1-based
    actuator: int  # 1..4, 2019 numbering
    pressure: float  # Pa, commanded gauge pressure

    @property
    def command(self) -> Pressures:
        """The command for this step: this pressure on this actuator alone, the others vented."""
        values = [0.0, 0.0, 0.0, 0.0]
        values[self.actuator - 1] = self.pressure
        return values[0], values[1], values[2], values[3]


def plan_steps(
    actuators: Sequence[int], pressures: Sequence[float], max_pressure: float
) -> tuple[Step, ...]:
    """
    Plan the steps of a goal: each actuator in turn, at each pressure (2019 §V-B).

    Empty ``actuators`` means all four, empty ``pressures`` the paper's 15.0, 18.5, 22.0 psi.
    Raises GoalError for an actuator outside 1..4 or repeated, and for a pressure that is not
    finite or outside [0, max_pressure] Pa.
    """
    max_pressure = positive('max_pressure', max_pressure, 'Pa')
    chosen = list(actuators) if len(actuators) else list(ACTUATORS)
    for index, actuator in enumerate(chosen):
        if isinstance(actuator, bool) or int(actuator) != actuator or actuator not in ACTUATORS:
            raise GoalError(f'actuators[{index}] = {actuator!r}: actuators are numbered 1..4')
    if len(set(chosen)) != len(chosen):
        raise GoalError(f'actuators {list(chosen)} name an actuator twice')
    levels = list(pressures) if len(pressures) else list(LEARNING_PRESSURES)
    for index, pressure in enumerate(levels):
        if not isinstance(pressure, int | float) or not math.isfinite(pressure):
            raise GoalError(
                f'pressures[{index}] = {pressure!r} must be a finite gauge pressure (Pa)'
            )
        if not 0.0 <= pressure <= max_pressure:
            raise GoalError(
                f'pressures[{index}] = {pressure:g} Pa ({pressure / PSI:.1f} psi) is outside '
                f'[0, {max_pressure:g}] Pa (max_pressure {max_pressure / PSI:.1f} psi)'
            )
    steps: list[Step] = []
    for actuator in chosen:
        for pressure in levels:
            steps.append(Step(len(steps) + 1, int(actuator), float(pressure)))
    return tuple(steps)


def settle_timeout(requested: float, default: float = DEFAULT_SETTLE_TIMEOUT) -> float:
    """Return a goal's settle timeout (s): 0 picks ``default``; negative, NaN or huge fail."""
    if not isinstance(requested, int | float) or not math.isfinite(requested):
        raise GoalError(f'settle_timeout = {requested!r} must be a finite duration (s)')
    if requested < 0.0 or requested > MAX_SETTLE_TIMEOUT:
        raise GoalError(
            f'settle_timeout = {requested:g} s is outside [0, {MAX_SETTLE_TIMEOUT:g}] s '
            '(0 = the default)'
        )
    return float(requested) if requested > 0.0 else default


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
    - the band is within ``band`` (no transient, oscillation or jump left in the window; the 3 IC
      reading noise of the default skin gives up to 0.046 1/m on a 15 mm segment);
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
    #: The regulator's bang-bang holds within its half band, 1.47 psi at power-up (DESIGN §5).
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
class LineFit:
    """Least-squares line through (t, value) samples."""

    mean_time: float  # s
    mean: float  # the value at mean_time
    slope: float  # per s
    band: float  # largest |value - line| of a sample

    def at(self, t: float) -> float:
        return self.mean + self.slope * (t - self.mean_time)


class WindowLines:
    """
    A sliding window of samples (t, (v_1, ..., v_k)) and each channel's least-squares line.

    The lines come from running sums: each sample is added once and trimmed once, so keeping a
    window's lines costs O(1) per sample where a fit from scratch is a pass over the window per
    check. Times are taken from ``origin`` (s) and channel i's values from ``offsets[i]`` (None:
    the first sample's, 0 for one not finite): the sums then hold the window's spread rather
    than the clock's or the values' size (S_tt = sum t^2 - (sum t)^2 / n keeps only the digits
    t has beyond it). A value that is not finite is counted, not summed: its channel's mean and
    slope are NaN while it is in the window. The sums restart exactly whenever the window empties.
    """

    def __init__(self, origin: float, offsets: Sequence[float] | None = None) -> None:
        self.origin = finite('origin', origin, 's')
        self.offsets: tuple[float, ...] = (
            () if offsets is None
            else tuple(finite(f'offsets[{i}]', v, '') for i, v in enumerate(offsets))
        )
        self._from_first = offsets is None
        #: The samples in the window, oldest first: (t in s, values as given).
        self.samples: deque[tuple[float, Sequence[float]]] = deque()
        self._clear()

    def _clear(self) -> None:
        channels = len(self.offsets)
        self.count = 0
        self._t = 0.0  # sum of t - origin
        self._tt = 0.0  # sum of (t - origin)^2
        self._v = [0.0] * channels  # sum of v - offset
        self._tv = [0.0] * channels  # sum of (t - origin) (v - offset)
        self._bad = [0] * channels  # values that are not finite

    def add(self, t: float, values: Sequence[float]) -> None:
        """Take the sample (t s, values) into the window (newest last)."""
        if self._from_first:
            self.offsets = tuple(v if math.isfinite(v) else 0.0 for v in values)
            self._from_first = False
            self._clear()
        elif len(values) != len(self.offsets):
            raise ValueError(f'a sample must have {len(self.offsets)} values (one per channel), '
                             f'got {len(values)}')
        self.samples.append((t, values))
        self._change(t, values, 1)

    def trim(self, horizon: float) -> int:
        """Drop the samples taken before ``horizon`` (s); return how many."""
        samples = self.samples
        dropped = 0
        while samples and samples[0][0] < horizon:
            t, values = samples.popleft()
            self._change(t, values, -1)
            dropped += 1
        return dropped

    def _change(self, t: float, values: Sequence[float], sign: int) -> None:
        count = self.count + sign
        if count == 0:
            self._clear()
            return
        self.count = count
        tau = t - self.origin
        weight = float(sign)
        self._t += weight * tau
        self._tt += weight * (tau * tau)
        v, tv, bad = self._v, self._tv, self._bad
        index = 0
        for value, offset in zip(values, self.offsets, strict=False):  # sized in add
            if math.isfinite(value):
                d = weight * (value - offset)
                v[index] += d
                tv[index] += tau * d
            else:
                bad[index] += sign
            index += 1

    def slope(self, channel: int) -> float:
        """Return the slope (per s) of channel's line; 0 when the times do not spread."""
        if self._bad[channel]:
            return math.nan
        n = self.count
        spread = self._tt - self._t * self._t / n
        if not spread > 0.0:
            return 0.0
        return (self._tv[channel] - self._t * self._v[channel] / n) / spread

    def mean(self, channel: int) -> float:
        """Return channel's mean over the window (NaN while a value not finite is in it)."""
        if self._bad[channel]:
            return math.nan
        return self.offsets[channel] + self._v[channel] / self.count

    def mean_offset(self) -> float:
        """Return the window's mean time, from ``origin`` (s)."""
        return self._t / self.count

    def line(self, channel: int, band: float = math.nan) -> LineFit:
        """Channel's line as a LineFit (its band, which the sums cannot give, as given)."""
        return LineFit(self.origin + self.mean_offset(), self.mean(channel), self.slope(channel),
                       band)


def fit_line(times: Sequence[float], values: Sequence[float]) -> LineFit:
    """Fit a least-squares line: robust to per-sample noise, the band is the worst residual."""
    if len(times) == 0 or len(times) != len(values):
        raise ValueError('times and values must be equally long and not empty (s, value)')
    t = [float(x) for x in times]
    v = [float(x) for x in values]
    lines = WindowLines(t[0])
    for sample_time, value in zip(t, v, strict=True):
        lines.add(sample_time, (value,))
    mean, slope, centre = lines.mean(0), lines.slope(0), lines.mean_offset()
    band = max(abs(value - (mean + slope * (sample_time - t[0] - centre)))
               for sample_time, value in zip(t, v, strict=True))
    return lines.line(0, band)


@dataclass(frozen=True)
class Convergence:
    """What the window's fit says of a held bend: where it is, where it goes, how steadily."""

    last: tuple[float, float]  # 1/m, (kappa_x, kappa_y) of the fitted lines at the last sample
    final: tuple[float, float]  # 1/m, the first-order creep extrapolation
    slope: tuple[float, float]  # 1/m per s
    band: float  # 1/m, largest distance of a sample from the fitted lines

    @property
    def remaining(self) -> float:
        """How far (1/m) the bend still is from its extrapolated final value."""
        return _remaining(self.last, self.final)

    @property
    def magnitude(self) -> float:
        """|kappa_final|, 1/m (2019 Eq 2)."""
        return math.hypot(*self.final)


def _remaining(last: tuple[float, float], final: tuple[float, float]) -> float:
    return math.hypot(final[0] - last[0], final[1] - last[1])


def creep_convergence(
    samples: Sequence[tuple[float, float, float]], creep_time: float
) -> Convergence:
    """
    Fit (t, kappa_x, kappa_y) samples by a line per axis and extrapolate first-order creep.

    For kappa(t) = kappa_final - A exp(-t / creep_time), kappa_final = kappa(t) + creep_time
    kappa'(t) at any t; a least-squares line's slope is the curve's at the window's mean time,
    where the line is the curve's mean, so the extrapolation starts there.
    """
    creep_time = positive('creep_time', creep_time, 's')
    if not samples:
        raise ValueError('samples must not be empty (s, 1/m, 1/m)')
    lines = WindowLines(samples[0][0])
    for t, kx, ky in samples:
        lines.add(t, (kx, ky))
    return _window_convergence(lines, creep_time)


def _window_convergence(lines: WindowLines, creep_time: float) -> Convergence:
    """Extrapolate the creep of the (kappa_x, kappa_y) lines of a window."""
    last, final, slope = _line_ends(lines, lines.samples[-1][0], creep_time)
    return Convergence(last, final, slope, _band(lines))


def _line_ends(
    lines: WindowLines, last_time: float, creep_time: float
) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """Return the lines at ``last_time``, their creep extrapolation and slopes (Convergence)."""
    mean_x, mean_y = lines.mean(0), lines.mean(1)
    slope_x, slope_y = lines.slope(0), lines.slope(1)
    last = last_time - lines.origin - lines.mean_offset()
    return (
        (mean_x + slope_x * last, mean_y + slope_y * last),
        (mean_x + creep_time * slope_x, mean_y + creep_time * slope_y),
        (slope_x, slope_y),
    )


def _band(lines: WindowLines) -> float:
    """Return the largest distance (1/m) of a (t, (kappa_x, kappa_y)) sample from its lines."""
    mean_x, mean_y = lines.mean(0), lines.mean(1)
    slope_x, slope_y = lines.slope(0), lines.slope(1)
    origin, centre = lines.origin, lines.mean_offset()
    band = 0.0
    for t, (kx, ky) in lines.samples:
        offset = t - origin - centre
        distance = math.hypot(kx - (mean_x + slope_x * offset), ky - (mean_y + slope_y * offset))
        if distance > band:
            band = distance
    return band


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
        return _window_convergence(self._kappa_lines, self.criteria.creep_time)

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
        last, final, _ = _line_ends(self._kappa_lines, self._kappa[-1][0],
                                    self.criteria.creep_time)
        if _remaining(last, final) > self._allowed(math.hypot(*final)):
            return False
        if self.pressure_problem():
            return False
        return not _band(self._kappa_lines) > self.criteria.band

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


@dataclass(frozen=True)
class StepSample:
    """One step of the sequence and what it measured; ``accepted`` False means excluded."""

    step: Step
    kappa_x: float  # 1/m, settled (offset-corrected) estimate
    kappa_y: float  # 1/m
    pressure: float  # Pa, measured on the driven actuator
    actuator_length: float  # m, 2019 Eq 6 at the measured curvature
    force: float  # N, 2019 Eq 3 at (pressure, actuator_length)
    stiffness: float  # N m^2; NaN when excluded
    accepted: bool
    note: str  # why excluded; '' when accepted

    @property
    def curvature(self) -> float:
        """Kappa = sqrt(kappa_x^2 + kappa_y^2), 2019 Eq 2."""
        return math.hypot(self.kappa_x, self.kappa_y)


def bend_direction(actuator: int) -> tuple[float, float]:
    """
    Return the unit (kappa_x, kappa_y) a contracting actuator ``actuator`` bends the segment to.

    Contraction shortens the line at the actuator, whose strain is kappa_x y - kappa_y x, so the
    bend is along (-y, x) of its position (2019 Eqs 6-7: actuator 3 gives kappa_y > 0).
    """
    x, y = SENSOR_DIRECTIONS[actuator - 1]
    return -y, x


def step_sample(
    step: Step,
    settled: Settled,
    radius: float,
    length: float,
    surface: ForceSurface,
    min_curvature: float = MIN_CURVATURE,
) -> StepSample:
    """
    K_b of one settled step: kappa (2019 Eq 2), l_a (2019 Eq 6), F (2019 Eq 3), K_b = r F / kappa.

    The step is excluded, with a note, when its curvature is too small to divide by, points away
    from the bend the driven actuator makes, or its pressure was not measured.
    """
    radius = positive('radius', radius, 'm')
    length = positive('length', length, 'm')
    kx, ky = settled.kappa_x, settled.kappa_y
    pressure = settled.pressures[step.actuator - 1]
    kappa = math.hypot(kx, ky)

    def excluded(
        note: str, actuator_length: float = math.nan, force: float = math.nan
    ) -> StepSample:
        return StepSample(step, kx, ky, pressure, actuator_length, force, math.nan, False, note)

    if not math.isfinite(pressure):
        return excluded(f'no measured pressure on actuator {step.actuator}')
    if kappa < min_curvature:
        return excluded(
            f'curvature {kappa:.3f} 1/m is below {min_curvature:g} 1/m: too small to divide by'
        )
    actuator_length = line_lengths(kx, ky, length, radius)[step.actuator - 1]
    force = surface.force(pressure, actuator_length)
    dx, dy = bend_direction(step.actuator)
    alignment = (kx * dx + ky * dy) / kappa
    if alignment < MIN_ALIGNMENT:
        return excluded(
            f'curvature ({kx:.2f}, {ky:.2f}) 1/m does not point the way actuator {step.actuator} '
            f'bends ({dx:+.0f}, {dy:+.0f}): check actuator and sensor numbering',
            actuator_length,
            force,
        )
    stiffness = bending_stiffness(radius, force, kappa, min_curvature)
    return StepSample(step, kx, ky, pressure, actuator_length, force, stiffness, True, '')


def unsettled_sample(step: Step, settled: Settled | None, timeout: float, why: str) -> StepSample:
    """Report a step that never settled within ``timeout`` s: it is never averaged in."""
    kx = settled.kappa_x if settled else math.nan
    ky = settled.kappa_y if settled else math.nan
    pressure = settled.pressures[step.actuator - 1] if settled else math.nan
    return StepSample(
        step,
        kx,
        ky,
        pressure,
        math.nan,
        math.nan,
        math.nan,
        False,
        f'did not settle within {timeout:g} s: {why}',
    )


@dataclass(frozen=True)
class LearningResult:
    success: bool
    message: str
    statistics: SampleStatistics | None
    samples: tuple[float, ...]  # accepted K_b, N m^2
    elastic_modulus: float  # Pa; 0 when I is unknown


def summarize(
    samples: Iterable[StepSample], material: MaterialSpec | None, radius: float
) -> LearningResult:
    """Mean, std and 95 % CI of the accepted samples (2019 §V-B), E = K_b / I (2018 Eq 4)."""
    steps = list(samples)
    accepted = tuple(s.stiffness for s in steps if s.accepted)
    if not accepted:
        return LearningResult(
            False,
            f'no valid sample in {len(steps)} steps: every step was excluded',
            None,
            (),
            0.0,
        )
    stats = sample_statistics(accepted)
    modulus = 0.0
    if material is not None:
        try:
            modulus = elastic_modulus(stats.mean, material.second_moment(radius))
        except ValueError:
            modulus = 0.0  # the section's I is unknown at this radius (e.g. a tube wider than r)
    excluded = len(steps) - len(accepted)
    message = (
        f'K_b = {stats.mean * 1e3:.1f} +/- {stats.std * 1e3:.1f} kN mm^2 from {len(accepted)} of '
        f'{len(steps)} steps'
    )
    if excluded:
        message += f' ({excluded} excluded)'
    return LearningResult(True, message, stats, accepted, modulus)


def same_segment(
    old_radius: float,
    old_length: float,
    new_radius: float,
    new_length: float,
    radius_tolerance: float = 1.0e-3,
    length_tolerance: float = 2.0e-3,
) -> bool:
    """
    Tell whether a new geometry is a re-measurement of the same segment.

    A learned K_b belongs to the segment it was learned on: when the skin is moved to another
    segment (the radius or length changes by more than a measurement's spread) it no longer holds.
    """
    return (
        abs(new_radius - old_radius) <= radius_tolerance
        and abs(new_length - old_length) <= length_tolerance
    )


# --- the sequence as a state machine --------------------------------------------------------
class Detector(Protocol):
    """What the sequence asks of a settle detector (``SettleDetector``, or one replacing it)."""

    def add_curvature(self, stamp: float, kappa_x: float, kappa_y: float) -> None: ...

    def add_pressures(self, stamp: float, pressures: Sequence[float]) -> None: ...

    def problem(self) -> str: ...

    def state(self) -> Settled | None: ...

    @property
    def settled(self) -> bool: ...


#: Builds the detector of one commanded state from (target in Pa, criteria, start time in s).
DetectorFactory = Callable[[Sequence[float], SettleCriteria, float], Detector]


@dataclass(frozen=True)
class SequenceSettings:
    """The settings a running sequence reads; the caller may replace them while it runs."""

    criteria: SettleCriteria = SettleCriteria()
    vent_pressure: float = DEFAULT_VENT_PRESSURE  # Pa
    rest_timeout: float = DEFAULT_SETTLE_TIMEOUT  # s, longest wait for rest between actuators
    stale_timeout: float = DEFAULT_STALE_TIMEOUT  # s

    def __post_init__(self) -> None:
        positive('vent_pressure', self.vent_pressure, 'Pa')
        positive('rest_timeout', self.rest_timeout, 's')
        positive('stale_timeout', self.stale_timeout, 's')

    @property
    def rest_criteria(self) -> SettleCriteria:
        """At rest: the settle criteria, with every pressure within ``vent_pressure`` of 0 Pa."""
        return replace(self.criteria, pressure_tolerance=self.vent_pressure)


@dataclass
class Readings:
    """When each stream was last heard (the caller's s) and the last measured pressures (Pa)."""

    pressure_at: float | None = None
    curvature_at: float | None = None
    pressures: Pressures = (math.nan, math.nan, math.nan, math.nan)

    def note_pressures(self, now: float, pressures: Sequence[float]) -> None:
        if len(pressures) != 4:
            raise ValueError(f'pressures must have 4 values in Pa, got {len(pressures)}')
        self.pressure_at = now
        self.pressures = (pressures[0], pressures[1], pressures[2], pressures[3])

    def note_curvature(self, now: float) -> None:
        self.curvature_at = now

    def pressure_age(self, now: float) -> float:
        """Seconds since the last measured pressures (inf when never heard)."""
        return math.inf if self.pressure_at is None else now - self.pressure_at

    def curvature_age(self, now: float) -> float:
        """Seconds since the last curvature (inf when never heard)."""
        return math.inf if self.curvature_at is None else now - self.curvature_at


class Outcome(enum.Enum):
    SUCCEEDED = 'succeeded'
    ABORTED = 'aborted'
    CANCELED = 'canceled'


@dataclass(frozen=True)
class StepStarted:
    """A step's command is held from ``at`` (s) on."""

    at: float
    step: Step
    total: int


@dataclass(frozen=True)
class StepFinished:
    """A step settled or timed out; ``sample`` says what it measured (feedback)."""

    at: float
    sample: StepSample
    total: int


@dataclass(frozen=True)
class Resting:
    """Between actuators: the segment is vented and waited on until it is at rest."""

    at: float
    after: int  # the actuator just driven
    before: int  # the actuator driven next


@dataclass(frozen=True)
class RestIncomplete:
    """The rest timed out with every pressure vented: the sequence goes on, with this warning."""

    at: float
    message: str


@dataclass(frozen=True)
class Finished:
    """The sequence ended: ``result`` holds its message and, on success, the learned K_b."""

    at: float
    outcome: Outcome
    result: LearningResult
    samples: tuple[StepSample, ...]

    @property
    def message(self) -> str:
        return self.result.message


Event = StepStarted | StepFinished | Resting | RestIncomplete | Finished


class _Phase(enum.Enum):
    READY = 'ready'  # not started
    STEP = 'step'  # holding a step's command until it settles or times out
    REST = 'rest'  # vented between actuators, until at rest or the rest timeout
    DONE = 'done'


class LearningSequence:
    """
    The stiffness learning sequence of 2019 §V-B as a state machine.

    Inputs, each with the caller's time stamp in s: ``start``, every ``curvature`` and
    ``pressures`` sample, a periodic ``tick``, ``cancel`` and ``abort``. Each returns the events it
    caused; ``command`` is what to hold on the actuators now (VENTED between actuators, when done
    and before the start). Each step holds its command until the detector says it settled (checked
    on every curvature sample) or the settle timeout passes (checked on ticks: an unsettled
    sample); between two actuators the segment is vented until at rest (``rest_criteria``) or
    ``rest_timeout``, which aborts when a pressure is still above ``vent_pressure`` and otherwise
    goes on with a RestIncomplete warning. A tick aborts when pressures are stale, or when
    curvature is stale and no estimator publishes it. Cancel and abort end at once, vented,
    keeping the samples taken for the result. Inputs after the end change nothing.
    """

    def __init__(
        self,
        steps: Sequence[Step],
        settle_timeout: float,
        radius: float,
        length: float,
        segment: SegmentSpec,
        settings: SequenceSettings | None = None,
        *,
        readings: Readings | None = None,
        detector: DetectorFactory = SettleDetector,
        curvature_topic: str = 'curvature',
    ) -> None:
        if not steps:
            raise ValueError('steps: a learning sequence needs at least one step')
        self.steps = tuple(steps)
        self.settle_timeout = positive('settle_timeout', settle_timeout, 's')
        self.radius = positive('radius', radius, 'm')
        self.length = positive('length', length, 'm')
        self.segment = segment
        #: Read at each step (criteria), each rest (rest criteria and timeout) and each tick.
        self.settings = settings if settings is not None else SequenceSettings()
        #: The streams as last heard; those from before the start count (readings given).
        self.readings = replace(readings) if readings is not None else Readings()
        self.curvature_topic = curvature_topic
        self._new_detector = detector
        self._phase = _Phase.READY
        self._index = 0  # the step held, or while resting the step that follows the rest
        self._detector: Detector | None = None
        self._deadline = math.inf
        self._samples: list[StepSample] = []
        self.finished: Finished | None = None

    # --- outputs -------------------------------------------------------------------------
    @property
    def command(self) -> Pressures:
        """The pressures (Pa) to hold on the four actuators now."""
        if self._phase is _Phase.STEP:
            return self.steps[self._index].command
        return VENTED

    @property
    def step(self) -> Step | None:
        """The step whose command is held now (None while resting, before the start or done)."""
        return self.steps[self._index] if self._phase is _Phase.STEP else None

    @property
    def resting(self) -> bool:
        return self._phase is _Phase.REST

    @property
    def done(self) -> bool:
        return self._phase is _Phase.DONE

    @property
    def samples(self) -> tuple[StepSample, ...]:
        return tuple(self._samples)

    # --- inputs --------------------------------------------------------------------------
    def start(self, now: float) -> list[Event]:
        """Hold the first step's command from ``now`` s on."""
        if self._phase is not _Phase.READY:
            raise RuntimeError('the learning sequence has started already')
        return self._begin_step(now)

    def curvature(self, now: float, kappa_x: float, kappa_y: float) -> list[Event]:
        """Take a curvature sample (1/m); one that is not finite is no reading, and ignored."""
        if not (math.isfinite(kappa_x) and math.isfinite(kappa_y)):
            return []
        self.readings.note_curvature(now)
        detector = self._detector
        if detector is None:
            return []
        detector.add_curvature(now, kappa_x, kappa_y)
        return self._settled(now) if detector.settled else []

    def pressures(self, now: float, pressures: Sequence[float]) -> list[Event]:
        """Take four measured pressures (Pa, NaN: a failed sensor); settling waits on curvature."""
        self.readings.note_pressures(now, pressures)
        if self._detector is not None:
            self._detector.add_pressures(now, pressures)
        return []

    def tick(self, now: float, estimator_publishing: bool) -> list[Event]:
        """
        Check periodically: stale readings abort, a passed deadline ends the step or the rest.

        ``estimator_publishing``: whether any node publishes the curvature stream now (a fact of
        the graph only the caller knows); without one, curvature that has gone stale aborts.
        """
        detector = self._detector
        if detector is None:
            return []
        stale = self.settings.stale_timeout
        pressure_age = self.readings.pressure_age(now)
        if pressure_age > stale:
            age = 'never' if self.readings.pressure_at is None else f'{pressure_age:.2f} s'
            return self.abort(now, f'stale readings: no pressure/measured for {age} '
                                   f'(stale_timeout {stale:g} s); is the driver running?')
        curvature_age = self.readings.curvature_age(now)
        if curvature_age > stale and not estimator_publishing:
            return self.abort(now, f'no curvature for {curvature_age:.2f} s and no estimator '
                                   f'publishes {self.curvature_topic}')
        if now < self._deadline:
            return []
        why = detector.problem()
        if curvature_age > stale:
            why = (f'no curvature for {curvature_age:.2f} s: the estimator withholds it '
                   '(see /diagnostics)')
        return self._timed_out(now, why)

    def cancel(self, now: float) -> list[Event]:
        """End now, vented; the model stays as it was."""
        if self._phase is _Phase.DONE:
            return []
        done, total = len(self._samples), len(self.steps)
        return self._stop(now, Outcome.CANCELED,
                          f'canceled after {done} of {total} steps; vented, model unchanged')

    def abort(self, now: float, reason: str) -> list[Event]:
        """End now, vented, for ``reason``; the model stays as it was."""
        if self._phase is _Phase.DONE:
            return []
        done, total = len(self._samples), len(self.steps)
        return self._stop(now, Outcome.ABORTED, f'aborted after {done} of {total} steps: '
                                                f'{reason}; vented, model unchanged')

    # --- transitions ---------------------------------------------------------------------
    def _hold(self, now: float, target: Pressures, criteria: SettleCriteria,
              timeout: float) -> None:
        self._detector = self._new_detector(target, criteria, now)
        self._deadline = now + timeout

    def _begin_step(self, now: float) -> list[Event]:
        step = self.steps[self._index]
        self._phase = _Phase.STEP
        self._hold(now, step.command, self.settings.criteria, self.settle_timeout)
        return [StepStarted(now, step, len(self.steps))]

    def _settled(self, now: float) -> list[Event]:
        if self._phase is _Phase.REST:
            return self._begin_step(now)
        assert self._detector is not None
        step = self.steps[self._index]
        state = self._detector.state()
        if state is None:  # a detector that calls a state without curvature settled
            return self._step_done(now, unsettled_sample(step, None, self.settle_timeout, ''))
        surface = self.segment.skin.actuators[step.actuator - 1]
        return self._step_done(now, step_sample(step, state, self.radius, self.length, surface))

    def _timed_out(self, now: float, why: str) -> list[Event]:
        if self._phase is _Phase.REST:
            vent = self.settings.vent_pressure
            if any(not p <= vent for p in self.readings.pressures):
                return self.abort(now, f'the segment did not vent: {why}')
            # Still creeping back: the next actuator's equilibrium does not depend on it.
            warning = RestIncomplete(now, f'not fully at rest between actuators: {why}')
            return [warning, *self._begin_step(now)]
        assert self._detector is not None
        step = self.steps[self._index]
        state = self._detector.state()
        return self._step_done(now, unsettled_sample(step, state, self.settle_timeout, why))

    def _step_done(self, now: float, sample: StepSample) -> list[Event]:
        self._samples.append(sample)
        events: list[Event] = [StepFinished(now, sample, len(self.steps))]
        self._index += 1
        if self._index == len(self.steps):
            return [*events, *self._complete(now)]
        previous, following = self.steps[self._index - 1], self.steps[self._index]
        if following.actuator == previous.actuator:
            return [*events, *self._begin_step(now)]
        self._phase = _Phase.REST
        self._hold(now, VENTED, self.settings.rest_criteria, self.settings.rest_timeout)
        return [*events, Resting(now, previous.actuator, following.actuator)]

    def _complete(self, now: float) -> list[Event]:
        result = summarize(self._samples, self.segment.material, self.radius)
        outcome = Outcome.SUCCEEDED if result.success else Outcome.ABORTED
        return self._finish(now, outcome, result)

    def _stop(self, now: float, outcome: Outcome, message: str) -> list[Event]:
        partial = summarize(self._samples, self.segment.material, self.radius)
        return self._finish(now, outcome, replace(partial, success=False, message=message))

    def _finish(self, now: float, outcome: Outcome, result: LearningResult) -> list[Event]:
        self._phase = _Phase.DONE
        self._detector = None
        self._deadline = math.inf
        self.finished = Finished(now, outcome, result, tuple(self._samples))
        return [self.finished]
