"""
Adaptive feedforward: the segment's K_b updated online from settled pairs of force and bend.

2019 §VI names it future work: "applying adaptive control to the feedforward model". While a
controller tracks, each settled state is one more 2019 Eq 2 measurement. With the pulling
forces F_j (2019 Eq 3 at the measured pressures and the lengths 2019 Eq 6 gives at the measured
curvature) and the direction d_j each actuator bends the segment (2019 Eq 7), statics reads
K_b kappa = r sum_j F_j d_j, so one settled state gives the least-squares sample

    K_j = r (F . kappa) / |kappa|^2,   F = sum_j F_j d_j,

weighted by |kappa|^2 (a small bend says little). The estimate is a recursive weighted mean with
exponential forgetting (recursive least squares on the one parameter), started from the model's
K_b with the weight of one unit bend.

A sample is refused, the estimate left as it was, when it is not settled (curvature and pressures
must stay within their bands over a window), when it bends less than MIN_CURVATURE (the learner's
bound), when an actuator is at max_pressure (saturated: the bend is what the pressure could do,
not what the model predicts) or outside its force surface's fitted length, or when it is not
finite. An accepted sample further than a factor ``outlier`` from the estimate is refused too, and
no single update moves the estimate by more than ``max_step`` of itself.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import NamedTuple

from skin_model.actuator import ForceSurface
from skin_model.kinematics import line_lengths
from skin_model.learning import bend_direction
from skin_model.stiffness import MIN_CURVATURE
from skin_model.units import PSI
from skin_model.validation import non_negative, positive


@dataclass(frozen=True)
class AdaptiveSettings:
    #: Weight left to the past per accepted sample (forgetting factor, 1 = never forget).
    forgetting: float = 0.98
    #: Largest change of K_b one update may make, as a fraction of K_b.
    max_step: float = 0.05
    #: A sample outside [K_b / outlier, K_b * outlier] is refused as an outlier.
    outlier: float = 2.0
    #: The state is settled when, over ``window`` s, curvature and pressures stay in their bands.
    window: float = 0.5  # s
    curvature_band: float = 0.05  # 1/m
    pressure_band: float = 0.5 * PSI  # Pa
    min_curvature: float = MIN_CURVATURE  # 1/m
    #: How close to max_pressure counts as saturated, Pa.
    saturation_margin: float = 0.5 * PSI

    def __post_init__(self) -> None:
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f'forgetting must lie in (0, 1] (unitless), got {self.forgetting}')
        positive('max_step', self.max_step, '(fraction)')
        if not (math.isfinite(self.outlier) and self.outlier > 1.0):
            raise ValueError(f'outlier must be a factor > 1 (unitless), got {self.outlier}')
        positive('window', self.window, 's')
        positive('curvature_band', self.curvature_band, '1/m')
        positive('pressure_band', self.pressure_band, 'Pa')
        non_negative('min_curvature', self.min_curvature, '1/m')
        non_negative('saturation_margin', self.saturation_margin, 'Pa')


class _Period(NamedTuple):
    t: float
    kx: float
    ky: float
    pressures: tuple[float, ...]


@dataclass(frozen=True)
class Update:
    """What one settled state did to the estimate."""

    sample: float  # N m^2, this state's K_b
    stiffness: float  # N m^2, the estimate after it
    accepted: bool
    note: str  # why refused; '' when accepted


class AdaptiveStiffness:
    """The recursive K_b estimate of one segment; feed every control period with ``add``."""

    def __init__(
        self,
        initial: float,
        radius: float,
        length: float,
        surfaces: Sequence[ForceSurface],
        max_pressure: float,
        settings: AdaptiveSettings | None = None,
    ) -> None:
        self.stiffness = positive('initial', initial, 'N m^2')
        self.radius = positive('radius', radius, 'm')
        self.length = positive('length', length, 'm')
        if len(surfaces) != 4:
            raise ValueError(f'surfaces must hold 4 actuator force surfaces, got {len(surfaces)}')
        self.surfaces = tuple(surfaces)
        self.max_pressure = positive('max_pressure', max_pressure, 'Pa')
        self.settings = settings or AdaptiveSettings()
        # The prior: the initial K_b with the weight of one unit bend.
        self._numerator = self.stiffness
        self._denominator = 1.0
        self._window: deque[_Period] = deque()
        self.samples = 0
        self.refused = 0
        self.last: Update | None = None

    def reset_window(self) -> None:
        """Forget the state being watched (the reference changed: a new state begins)."""
        self._window.clear()

    def add(
        self, t: float, kappa: tuple[float, float], pressures: Sequence[float]
    ) -> Update | None:
        """Take one period's curvature (1/m) and measured pressures (Pa) at time ``t`` (s)."""
        values = (t, kappa[0], kappa[1], *pressures)
        if len(pressures) != 4 or not all(math.isfinite(v) for v in values):
            self._window.clear()  # a hole in the data: the state must be seen settled anew
            return None
        window = self._window
        window.append(_Period(t, kappa[0], kappa[1], tuple(pressures)))
        while window and window[0].t < t - self.settings.window:
            window.popleft()
        if not self._settled():
            return None
        kx = sum(w.kx for w in window) / len(window)
        ky = sum(w.ky for w in window) / len(window)
        mean = [sum(w.pressures[j] for w in window) / len(window) for j in range(4)]
        window.clear()  # one sample per settled window: consecutive periods are not independent
        return self._update(kx, ky, mean)

    def _settled(self) -> bool:
        window = self._window
        settings = self.settings
        if len(window) < 3 or window[-1].t - window[0].t < 0.8 * settings.window:
            return False
        columns = [([w.kx for w in window], settings.curvature_band),
                   ([w.ky for w in window], settings.curvature_band)]
        columns += [([w.pressures[j] for w in window], settings.pressure_band) for j in range(4)]
        return all(max(values) - min(values) <= band for values, band in columns)

    def _refuse(self, sample: float, note: str) -> Update:
        self.refused += 1
        self.last = Update(sample, self.stiffness, False, note)
        return self.last

    def _update(self, kx: float, ky: float, pressures: Sequence[float]) -> Update:
        settings = self.settings
        bend = math.hypot(kx, ky)
        if bend < settings.min_curvature:
            return self._refuse(math.nan, f'bend {bend:.2f} 1/m is below '
                                          f'{settings.min_curvature:g} 1/m: too small to divide '
                                          'by')
        ceiling = self.max_pressure - settings.saturation_margin
        if any(p >= ceiling for p in pressures):
            return self._refuse(math.nan, 'an actuator is at max_pressure: saturated')
        lengths = line_lengths(kx, ky, self.length, self.radius)
        fx = fy = 0.0
        for index, (surface, pressure, length) in enumerate(
            zip(self.surfaces, pressures, lengths, strict=True)
        ):
            if pressure <= 0.0:
                continue
            if not surface.length_min <= length <= surface.length_max:
                return self._refuse(math.nan, f'actuator {index + 1} at {length * 1e3:.1f} mm, '
                                              'outside its fitted force surface')
            dx, dy = bend_direction(index + 1)
            force = surface.force(pressure, length)
            fx += force * dx
            fy += force * dy
        sample = self.radius * (fx * kx + fy * ky) / (bend * bend)  # 2019 Eq 2, least squares
        if not (math.isfinite(sample) and sample > 0.0):
            return self._refuse(sample, f'sample {sample:.3g} N m^2 is not a stiffness')
        ratio = sample / self.stiffness
        if not 1.0 / settings.outlier <= ratio <= settings.outlier:
            return self._refuse(sample, f'sample {sample * 1e3:.1f} kN mm^2 is more than a '
                                        f'factor {settings.outlier:g} from the estimate')
        weight = bend * bend
        self._numerator = settings.forgetting * self._numerator + sample * weight
        self._denominator = settings.forgetting * self._denominator + weight
        proposed = self._numerator / self._denominator
        limit = settings.max_step * self.stiffness
        self.stiffness = min(max(proposed, self.stiffness - limit), self.stiffness + limit)
        if self.stiffness != proposed:
            # The bounded estimate is the state: the sums follow it, so the next update starts
            # from where the estimate is, not from the jump that was refused.
            self._numerator = self.stiffness * self._denominator
        self.samples += 1
        self.last = Update(sample, self.stiffness, True, '')
        return self.last

