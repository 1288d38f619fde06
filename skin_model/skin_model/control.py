"""Curvature control laws: feedforward (2019 Eqs 5-7) and incremental PD feedback (2019 Eq 8)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from skin_model.actuator import ForceSurface
from skin_model.defaults import MAX_PRESSURE
from skin_model.kinematics import line_lengths
from skin_model.pressures import clamp_pressures, Pressures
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

    Eq 8 as printed divides the error itself by dt; the derivative term here uses the change of
    the error, (e - e_prev) / dt, which is what a PD law means (DESIGN §5). For kappa_d > 0 on an
    axis the actuator on its concave side (3 for y, 4 for x) integrates the increments and its
    antagonist is vented; for kappa_d < 0 the roles swap; for kappa_d = 0 both are vented. The
    accumulated pressure is bounded so that base + accumulated stays in [0, max_pressure] (no
    windup), where base is the feedforward pressure in ff_fb mode and 0 in pure feedback.
    """

    def __init__(
        self,
        kp: float = DEFAULT_KP,
        kd: float = DEFAULT_KD,
        max_pressure: float = MAX_PRESSURE,
    ) -> None:
        self.kp = non_negative('kp', kp, 'Pa per 1/m')
        self.kd = non_negative('kd', kd, 'Pa s per 1/m')
        self.max_pressure = positive('max_pressure', max_pressure, 'Pa')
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
        increment = self.kp * error + self.kd * derivative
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
