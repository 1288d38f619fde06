"""
The stiffness learning sequence: plan, settle detection, per-step K_b and the result (2019 §V-B).

2019 §V-B: each actuator in turn is pressurised to 15.0, 18.5 and 22.0 psi; at each condition the
settled curvature gives one K_b = r F / kappa (2019 Eq 2), F from the actuator's force surface
(2019 Eq 3) at the length 2019 Eq 6 gives it at the measured curvature; the 12 samples are
averaged. E = K_b / I (2018 Eq 4) when the section's second moment is known.

The learner node runs the sequence; everything here is pure: time is the caller's stamp in s.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math

import numpy as np

from skin_model.actuator import ForceSurface
from skin_model.defaults import LEARNING_PRESSURES
from skin_model.kinematics import line_lengths, SENSOR_DIRECTIONS
from skin_model.pressures import Pressures
from skin_model.skin import MaterialSpec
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
    When a step has settled (a rate threshold with a timeout, not a fixed wait).

    Over the last ``window`` s the curvature changes slower than
    ``curvature_rate`` and every measured pressure stays within ``pressure_tolerance`` of its
    command, changing slower than ``pressure_rate``.
    """

    window: float = 0.3  # s
    curvature_rate: float = 0.3  # 1/m per s
    #: The regulator's bang-bang holds within its half band, 1.47 psi at power-up (DESIGN §5).
    pressure_tolerance: float = 2.0 * PSI  # Pa
    pressure_rate: float = 2.0 * PSI  # Pa per s
    min_samples: int = 5

    def __post_init__(self) -> None:
        positive('window', self.window, 's')
        positive('curvature_rate', self.curvature_rate, '1/m/s')
        positive('pressure_tolerance', self.pressure_tolerance, 'Pa')
        positive('pressure_rate', self.pressure_rate, 'Pa/s')
        if self.min_samples < 2:
            raise ValueError(f'min_samples must be >= 2 (samples), got {self.min_samples}')


def _slope(samples: Sequence[tuple[float, float]]) -> float:
    """Least-squares rate of change of (t, value) samples: robust to per-sample noise."""
    t = np.array([s[0] for s in samples])
    v = np.array([s[1] for s in samples])
    dt = t - t.mean()
    denominator = float(np.dot(dt, dt))
    if denominator <= 0.0:
        return 0.0
    return float(np.dot(dt, v - v.mean()) / denominator)


@dataclass(frozen=True)
class Settled:
    """Window means at the moment a step settled."""

    kappa_x: float  # 1/m
    kappa_y: float  # 1/m
    pressures: Pressures  # Pa, measured


class SettleDetector:
    """
    Decide when a commanded state has settled, from curvature and measured pressure streams.

    Feed every curvature (1/m) and measured pressure (Pa) sample with its arrival time; ``settled``
    holds once the last ``window`` s meet the criteria. The window only ever holds samples taken
    after the detector started, so the state before the new command cannot pass for settled.
    """

    def __init__(
        self, target: Sequence[float], criteria: SettleCriteria, started_at: float
    ) -> None:
        if len(target) != 4:
            raise ValueError(f'target must have 4 pressures in Pa, got {len(target)}')
        self.target = tuple(finite(f'target[{i}]', p, 'Pa') for i, p in enumerate(target))
        self.criteria = criteria
        self.started_at = finite('started_at', started_at, 's')
        self._kappa: deque[tuple[float, float, float]] = deque()
        self._pressure: deque[tuple[float, Pressures]] = deque()

    def _trim(self, now: float) -> None:
        horizon = now - self.criteria.window
        while self._kappa and self._kappa[0][0] < horizon:
            self._kappa.popleft()
        while self._pressure and self._pressure[0][0] < horizon:
            self._pressure.popleft()

    def add_curvature(self, stamp: float, kappa_x: float, kappa_y: float) -> None:
        if stamp < self.started_at or not (math.isfinite(kappa_x) and math.isfinite(kappa_y)):
            return
        self._kappa.append((stamp, kappa_x, kappa_y))
        self._trim(stamp)

    def add_pressures(self, stamp: float, pressures: Sequence[float]) -> None:
        if stamp < self.started_at or len(pressures) != 4:
            return
        self._pressure.append((stamp, (pressures[0], pressures[1], pressures[2], pressures[3])))
        self._trim(stamp)

    def _covered(
        self, samples: Sequence[tuple[float, object]] | Sequence[tuple[float, float, float]]
    ) -> bool:
        """Enough samples spanning most of the window (sample times jitter)."""
        if len(samples) < self.criteria.min_samples:
            return False
        return samples[-1][0] - samples[0][0] >= 0.8 * self.criteria.window

    def curvature_rate(self) -> float:
        """|d kappa / dt| over the window, 1/m per s (inf until the window is covered)."""
        if not self._covered(self._kappa):
            return math.inf
        rate_x = _slope([(t, kx) for t, kx, _ in self._kappa])
        rate_y = _slope([(t, ky) for t, _, ky in self._kappa])
        return math.hypot(rate_x, rate_y)

    def pressure_problem(self) -> str:
        """Why the measured pressures are not steady at their commands ('' when they are)."""
        if not self._covered(self._pressure):
            return 'measured pressures not yet steady over the window'
        for index in range(4):
            target = self.target[index]
            values = [p[index] for _, p in self._pressure]
            worst = max(values, key=lambda v: abs(v - target))
            if not math.isfinite(worst) or abs(worst - target) > self.criteria.pressure_tolerance:
                return (
                    f'actuator {index + 1} measured {worst / PSI:.2f} psi, not within '
                    f'{self.criteria.pressure_tolerance / PSI:.2f} psi of {target / PSI:.2f} psi'
                )
            rate = abs(_slope([(t, p[index]) for t, p in self._pressure]))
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
        rate = self.curvature_rate()
        if rate > self.criteria.curvature_rate:
            if math.isinf(rate):
                return 'curvature not yet observed over the whole window'
            return (
                f'curvature still changing at {rate:.2f} 1/m/s '
                f'(threshold {self.criteria.curvature_rate:g} 1/m/s)'
            )
        return ''

    @property
    def settled(self) -> bool:
        return self.problem() == ''

    def state(self) -> Settled | None:
        """Window means of curvature and measured pressures (None before any curvature)."""
        if not self._kappa:
            return None
        kx = float(np.mean([k[1] for k in self._kappa]))
        ky = float(np.mean([k[2] for k in self._kappa]))
        if self._pressure:
            means = np.mean([p for _, p in self._pressure], axis=0)
            pressures: Pressures = (
                float(means[0]),
                float(means[1]),
                float(means[2]),
                float(means[3]),
            )
        else:
            pressures = (math.nan, math.nan, math.nan, math.nan)
        return Settled(kx, ky, pressures)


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


class ActuationClaims:
    """
    Who commands a segment's actuators, from the latched ``actuation/owner`` topic.

    Every claimant publishes its node name when it takes the actuators and '' when it lets go, on
    one transient-local topic of depth 1. A late subscriber receives the last sample of every
    publisher in no particular order, so the current owner is the sample with the latest source
    timestamp, not the last one delivered.
    """

    def __init__(self) -> None:
        self._owner = ''
        self._stamp = -math.inf

    def update(self, owner: str, source_stamp: float) -> None:
        if source_stamp >= self._stamp:
            self._owner = owner
            self._stamp = source_stamp

    @property
    def owner(self) -> str:
        return self._owner

    def held_by_other(self, me: str) -> bool:
        return self._owner not in ('', me)
