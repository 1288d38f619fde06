"""Curvature control laws: feedforward (2019 Eqs 5-7) and incremental PD feedback (2019 Eq 8)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from skin_model.actuator import ForceSurface
from skin_model.defaults import MAX_PRESSURE
from skin_model.kinematics import line_lengths
from skin_model.pressures import clamp_pressures, Pressures, VENTED
from skin_model.units import PSI
from skin_model.validation import finite, non_negative, positive, vector

#: 2019 §V-B gains: kp = 0.75 psi per 1/m, kd = 0.005 psi s per 1/m, run at 10 Hz.
DEFAULT_KP = 0.75 * PSI  # Pa per 1/m
DEFAULT_KD = 0.005 * PSI  # Pa s per 1/m
DEFAULT_RATE = 10.0  # Hz


def feedforward_forces(
    kappa_x: float, kappa_y: float, bending_stiffness: float, radius: float
) -> Pressures:
    """
    Actuator tensions (N) for a desired curvature: 2019 Eq 7.

    Only the actuator on the concave side pulls, F = |kappa| K_b / r; its antagonist is vented.
    """
    kappa_x = finite('kappa_x', kappa_x, '1/m')
    kappa_y = finite('kappa_y', kappa_y, '1/m')
    bending_stiffness = positive('bending_stiffness', bending_stiffness, 'N m^2')
    radius = positive('radius', radius, 'm')
    fy = abs(kappa_y) * bending_stiffness / radius
    fx = abs(kappa_x) * bending_stiffness / radius
    return (
        fy if kappa_y < 0.0 else 0.0,  # Eq 7c
        fx if kappa_x < 0.0 else 0.0,  # Eq 7d
        fy if kappa_y > 0.0 else 0.0,  # Eq 7a
        fx if kappa_x > 0.0 else 0.0,  # Eq 7b
    )


def feedforward_pressures(
    kappa_x: float,
    kappa_y: float,
    bending_stiffness: float,
    radius: float,
    length: float,
    surfaces: Sequence[ForceSurface],
) -> Pressures:
    """
    Gauge pressures (Pa) that hold a desired curvature by the static model: 2019 Eqs 5-7.

    Each pulling actuator works at the length Eq 6 gives it; Eq 5 inverts its force surface there.
    The result is not clamped: the caller (and, in the end, the driver) bounds it.
    """
    if len(surfaces) != 4:
        raise ValueError(f'surfaces must hold 4 actuator force surfaces, got {len(surfaces)}')
    forces = feedforward_forces(kappa_x, kappa_y, bending_stiffness, radius)
    lengths = line_lengths(kappa_x, kappa_y, length, radius)
    p = [0.0, 0.0, 0.0, 0.0]
    for index in range(4):
        if forces[index] > 0.0:
            try:
                p[index] = surfaces[index].pressure_for_force(forces[index], lengths[index])
            except ValueError as error:
                raise ValueError(f'actuator {index + 1}: {error}') from None
    return p[0], p[1], p[2], p[3]




@dataclass
class _AxisState:
    previous_error: float | None = None


class IncrementalPD:
    """
    2019 Eq 8: each period the pulling actuator's pressure changes by kp e + kd de/dt.

    The paper's gains are per 10 Hz period. At another rate the increment is scaled by
    dt / ``period`` (``period`` = 0.1 s, the paper's), so the law integrates the same pressure per
    second of error whatever the rate: at 10 Hz it is Eq 8 exactly.

    Eq 8 as printed divides the error itself by dt; the derivative term here uses the change of
    the error, (e - e_prev) / dt, which is what a PD law means (docs/design.md §5). For kappa_d > 0
    on an axis the actuator on its concave side (3 for y, 4 for x) integrates the increments and
    its antagonist is vented; for kappa_d < 0 the roles swap; for kappa_d = 0 both are vented. The
    accumulated pressure is bounded so that base + accumulated stays in [0, max_pressure] (no
    windup), where base is the feedforward pressure in ff_fb mode and 0 in pure feedback.
    """

    def __init__(
        self,
        kp: float = DEFAULT_KP,
        kd: float = DEFAULT_KD,
        max_pressure: float = MAX_PRESSURE,
        period: float = 1.0 / DEFAULT_RATE,
    ) -> None:
        self.kp = non_negative('kp', kp, 'Pa per 1/m')
        self.kd = non_negative('kd', kd, 'Pa s per 1/m')
        self.max_pressure = positive('max_pressure', max_pressure, 'Pa')
        self.period = positive('period', period, 's')
        self._accumulated = [0.0, 0.0, 0.0, 0.0]
        self._axes = {'x': _AxisState(), 'y': _AxisState()}

    def reset(self) -> None:
        self._accumulated = [0.0, 0.0, 0.0, 0.0]
        self._axes = {'x': _AxisState(), 'y': _AxisState()}

    @property
    def accumulated(self) -> Pressures:
        a = self._accumulated
        return a[0], a[1], a[2], a[3]

    def _axis(
        self,
        axis: str,
        desired: float,
        measured: float,
        dt: float,
        pull_positive: int,
        pull_negative: int,
        base: Sequence[float],
    ) -> None:
        state = self._axes[axis]
        error = desired - measured
        derivative = 0.0 if state.previous_error is None else (error - state.previous_error) / dt
        state.previous_error = error
        increment = (self.kp * error + self.kd * derivative) * (dt / self.period)
        acc = self._accumulated
        if desired > 0.0:
            acc[pull_negative] = -base[pull_negative]
            acc[pull_positive] += increment
        elif desired < 0.0:
            acc[pull_positive] = -base[pull_positive]
            acc[pull_negative] -= increment
        else:
            acc[pull_positive] = -base[pull_positive]
            acc[pull_negative] = -base[pull_negative]
        for index in (pull_positive, pull_negative):
            acc[index] = min(max(acc[index], -base[index]), self.max_pressure - base[index])

    def step(
        self,
        desired: tuple[float, float],
        measured: tuple[float, float],
        dt: float,
        base: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
    ) -> Pressures:
        """
        One control period: returns base + accumulated pressures (Pa), each in [0, max].

        ``desired`` and ``measured`` are (kappa_x, kappa_y) in 1/m, ``dt`` the period in s. A
        non-finite or wrongly sized argument raises ValueError and leaves the state untouched.
        """
        dt = positive('dt', dt, 's')
        kx_d, ky_d = vector('desired', desired, 2, '1/m')
        kx, ky = vector('measured', measured, 2, '1/m')
        base_c = clamp_pressures(vector('base', base, 4, 'Pa'), self.max_pressure)
        # Eq 8a/8c: y axis uses actuators 3 (kappa_y > 0) and 1; Eq 8b/8d: x uses 4 and 2.
        self._axis('y', ky_d, ky, dt, 2, 0, base_c)
        self._axis('x', kx_d, kx, dt, 3, 1, base_c)
        acc = self._accumulated
        # The bounds above hold up to rounding; clamp so 0 and max are exact.
        return clamp_pressures(
            [b + a for b, a in zip(base_c, acc, strict=True)], self.max_pressure
        )


MODES = ('ff', 'fb', 'ff_fb')


@dataclass(frozen=True)
class ControlModel:
    """What feedforward needs of a segment: its geometry, K_b and actuators (2019 Eqs 5-7)."""

    radius: float  # m
    length: float  # m
    bending_stiffness: float  # N m^2
    surfaces: tuple[ForceSurface, ...]

    def __post_init__(self) -> None:
        positive('radius', self.radius, 'm')
        positive('length', self.length, 'm')
        positive('bending_stiffness', self.bending_stiffness, 'N m^2')
        if len(self.surfaces) != 4:
            raise ValueError(f'surfaces must hold 4 actuator force surfaces, got '
                             f'{len(self.surfaces)}')


@dataclass(frozen=True)
class ReachableSet:
    """
    The curvatures a segment can hold within max_pressure, per axis and sign, 1/m.

    Each axis has its own pulling actuator per sign (2019 Eq 7), so the set is a rectangle:
    kappa_x in [-x_negative, x_positive], kappa_y in [-y_negative, y_positive].
    """

    x_positive: float
    x_negative: float
    y_positive: float
    y_negative: float

    def clamp(self, kappa_x: float, kappa_y: float) -> tuple[float, float, bool]:
        """Return the nearest reachable (kappa_x, kappa_y) and whether it had to move."""
        kx = min(max(kappa_x, -self.x_negative), self.x_positive)
        ky = min(max(kappa_y, -self.y_negative), self.y_positive)
        return kx, ky, (kx, ky) != (kappa_x, kappa_y)


def _reachable_magnitude(
    surface: ForceSurface, model: ControlModel, max_pressure: float
) -> float:
    """
    Largest |kappa| one actuator holds at max_pressure: F(p_max, l_a) = |kappa| K_b / r.

    The pulling actuator shortens with the bend, l_a = l (1 - |kappa| r) (2019 Eq 6), and the
    force it makes falls with it (2019 Eq 3), while the force the bend needs grows (Eq 7): the
    balance is found by bisection, within the lengths the force surface was fitted over.
    """
    r, length, stiffness = model.radius, model.length, model.bending_stiffness
    upper = (1.0 - surface.length_min / length) / r  # shortest fitted actuator length

    def surplus(kappa: float) -> float:
        return surface.force(max_pressure, length * (1.0 - kappa * r)) - kappa * stiffness / r

    if upper <= 0.0 or surplus(0.0) <= 0.0:
        return 0.0
    if surplus(upper) >= 0.0:
        return upper
    low, high = 0.0, upper
    for _ in range(60):  # far below the noise of any curvature estimate
        middle = 0.5 * (low + high)
        if surplus(middle) >= 0.0:
            low = middle
        else:
            high = middle
    return low


def reachable_set(model: ControlModel, max_pressure: float) -> ReachableSet:
    """Return the curvatures feedforward can command within ``max_pressure`` Pa (Eqs 3, 6, 7)."""
    max_pressure = positive('max_pressure', max_pressure, 'Pa')
    # Actuator 4 bends to +kappa_x, 2 to -kappa_x, 3 to +kappa_y, 1 to -kappa_y (Eq 7).
    a1, a2, a3, a4 = (_reachable_magnitude(s, model, max_pressure) for s in model.surfaces)
    return ReachableSet(x_positive=a4, x_negative=a2, y_positive=a3, y_negative=a1)


@dataclass(frozen=True)
class ControlOutput:
    """One period of the controller: what it commands and why."""

    pressures: Pressures  # Pa, sent: feedforward + feedback, in [0, max_pressure]
    feedforward: Pressures  # Pa, the model's part (zeros in fb mode)
    feedback: Pressures  # Pa, pressures - feedforward (the PD part after bounding)
    error: tuple[float, float]  # (kappa_x, kappa_y) reference - measured, 1/m
    reference: tuple[float, float]  # 1/m, after clamping to the reachable set
    clamped: bool  # the reference was outside the reachable set


class CurvatureController:
    """
    Feedforward (2019 Eqs 5-7), incremental PD feedback (2019 Eq 8), or both, for one segment.

    ``ff`` commands the model's pressures for the reference; ``fb`` integrates PD increments from
    zero; ``ff_fb`` integrates them on top of the feedforward pressures. Every output lies in
    [0, max_pressure] and the PD stops integrating while bounded (IncrementalPD). A reference
    outside what the model can reach is clamped to the reachable set first (ff and ff_fb need a
    model; fb uses it only for that clamp, when it has one). ``model`` may be replaced at any time;
    the PD state carries over.

    ``hold`` (ff_fb only, s): after the reference changes, the feedback waits this long, starting
    from zero, before it corrects. The feedforward alone brings the segment to the model's
    equilibrium in the plant's own settling time; a PD that integrates the error of that transient
    (2019 Eq 8 as printed, ``hold`` = 0) only adds overshoot, and what is left for it is the
    model's error, which shows once the segment has settled.
    """

    def __init__(
        self,
        mode: str,
        max_pressure: float = MAX_PRESSURE,
        kp: float = DEFAULT_KP,
        kd: float = DEFAULT_KD,
        model: ControlModel | None = None,
        period: float = 1.0 / DEFAULT_RATE,
        hold: float = 0.0,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}, got {mode!r}')
        self.mode = mode
        self.max_pressure = positive('max_pressure', max_pressure, 'Pa')
        self.pd = IncrementalPD(kp, kd, self.max_pressure, period)
        self.hold = non_negative('hold', hold, 's')
        self._held_reference: tuple[float, float] | None = None
        self._since_change = 0.0
        self._model: ControlModel | None = None
        self._reachable: ReachableSet | None = None
        self.model = model

    @property
    def model(self) -> ControlModel | None:
        return self._model

    @model.setter
    def model(self, model: ControlModel | None) -> None:
        self._model = model
        self._reachable = None if model is None else reachable_set(model, self.max_pressure)

    @property
    def reachable(self) -> ReachableSet | None:
        return self._reachable

    @property
    def needs_model(self) -> bool:
        return self.mode != 'fb'

    def reset(self) -> None:
        """Forget the PD state (on enable, after a stale spell): start from the feedforward."""
        self.pd.reset()
        self._held_reference = None

    def feedforward(self, kappa_x: float, kappa_y: float) -> Pressures:
        """Return the model's pressures for a reachable reference, bounded to [0, max]."""
        model = self._model
        if model is None:
            raise ValueError(f'mode {self.mode} needs a segment model (none yet)')
        pressures = feedforward_pressures(kappa_x, kappa_y, model.bending_stiffness,
                                          model.radius, model.length, model.surfaces)
        return clamp_pressures(pressures, self.max_pressure)

    def step(
        self, reference: tuple[float, float], measured: tuple[float, float] | None, dt: float
    ) -> ControlOutput:
        """
        One control period: reference and measured (kappa_x, kappa_y) in 1/m, ``dt`` in s.

        ``measured`` may be None in ff mode only. Raises ValueError (naming the argument and its
        unit) for a reference or measurement that is not finite, or a missing model; the PD state
        is left as it was.
        """
        ref_x, ref_y = vector('reference', reference, 2, '1/m')
        clamped = False
        if self._reachable is not None:
            ref_x, ref_y, clamped = self._reachable.clamp(ref_x, ref_y)
        if measured is None and self.mode != 'ff':
            raise ValueError(f'mode {self.mode} needs a measured curvature (1/m)')
        meas = None if measured is None else vector('measured', measured, 2, '1/m')
        base = self.feedforward(ref_x, ref_y) if self.needs_model else VENTED
        dt = positive('dt', dt, 's')
        if self.mode == 'ff_fb' and self.hold > 0.0:
            if self._held_reference != (ref_x, ref_y):
                self._held_reference = (ref_x, ref_y)
                self._since_change = 0.0
                self.pd.reset()
            else:
                self._since_change += dt
        if self.mode == 'ff' or (self.mode == 'ff_fb' and self._since_change < self.hold):
            pressures = base
        else:
            assert meas is not None
            pressures = self.pd.step((ref_x, ref_y), (meas[0], meas[1]), dt, base=base)
        error = (0.0, 0.0) if meas is None else (ref_x - meas[0], ref_y - meas[1])
        feedback = tuple(p - b for p, b in zip(pressures, base, strict=True))
        return ControlOutput(
            pressures, base, (feedback[0], feedback[1], feedback[2], feedback[3]), error,
            (ref_x, ref_y), clamped,
        )
