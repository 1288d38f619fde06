"""McKibben actuator force surface F(p, l) (2019 Eq 3), its inverse (2019 Eq 5) and its fit."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skin_model.validation import array, finite, FloatArray, non_negative, positive

#: Rest length of the 2018 actuators; Table II strain is contraction over this length.
TABLE_II_ACTUATOR_LENGTH = 0.120
#: The Table II curves span 120 mm down to 80 mm.
TABLE_II_STRAIN_RANGE = (0.0, 1.0 / 3.0)
#: 2018 Table II: for each actuator, (pressure in Pa, b0, b1, b2) with F = b0 e^2 + b1 e + b2 in N.
TABLE_II: dict[int, tuple[tuple[float, float, float, float], ...]] = {
    1: ((69e3, 192.6, -116.5, 17.9), (103e3, 214.8, -141.1, 23.3), (138e3, 229.3, -180.3, 34.3)),
    2: ((69e3, 179.5, -114.2, 18.2), (103e3, 181.2, -140.4, 26.9), (138e3, 193.8, -171.9, 35.1)),
    3: ((69e3, 207.0, -123.5, 19.0), (103e3, 206.5, -138.8, 23.7), (138e3, 232.9, -185.1, 35.4)),
    4: ((69e3, 179.4, -104.7, 15.4), (103e3, 200.1, -135.1, 22.8), (138e3, 216.1, -170.1, 33.2)),
}
#: dF/dp below this (N/Pa) makes the inverse ill-posed: pressure no longer buys force.
MIN_FORCE_GAIN = 1e-6


@dataclass(frozen=True)
class ForceSurface:
    """F = b0 + b1 p + b2 l + b3 p l + b4 l^2 in N, Pa and m, on [length_min, length_max]."""

    b0: float  # N
    b1: float  # N/Pa
    b2: float  # N/m
    b3: float  # N/(Pa m)
    b4: float  # N/m^2
    length_min: float = 0.080  # m
    length_max: float = 0.120  # m

    def __post_init__(self) -> None:
        for name, unit in (
            ('b0', 'N'),
            ('b1', 'N/Pa'),
            ('b2', 'N/m'),
            ('b3', 'N/(Pa m)'),
            ('b4', 'N/m^2'),
        ):
            finite(name, getattr(self, name), unit)
        positive('length_min', self.length_min, 'm')
        positive('length_max', self.length_max, 'm')
        if self.length_max <= self.length_min:
            raise ValueError('length_max must exceed length_min (m)')

    def surface(self, pressure: float, length: float) -> float:
        """Raw 2019 Eq 3, unclamped (may be negative where the fit extrapolates)."""
        return (
            self.b0
            + self.b1 * pressure
            + self.b2 * length
            + self.b3 * pressure * length
            + self.b4 * length * length
        )

    def force(self, pressure: float, length: float) -> float:
        """
        Actuator tension (N) at gauge ``pressure`` (Pa) and ``length`` (m): Eq 3, >= 0.

        A McKibben actuator only pulls, and a vented one (p <= 0) pulls nothing.
        """
        if pressure <= 0.0:
            return 0.0
        return max(0.0, self.surface(pressure, length))

    def force_gain(self, length: float) -> float:
        """dF/dp at ``length``: b1 + b3 l (N/Pa)."""
        return self.b1 + self.b3 * length

    def pressure_for_force(self, force: float, length: float) -> float:
        """
        Gauge pressure (Pa) that gives ``force`` (N) at ``length`` (m): 2019 Eq 5.

        Zero force means vented (0 Pa). Raises ValueError outside the fitted length range or where
        dF/dp <= 0, where no pressure produces the force. A request below the vented force of the
        fit returns 0 Pa: the actuator cannot push.
        """
        force = non_negative('force', force, 'N')
        length = finite('length', length, 'm')
        if force == 0.0:
            return 0.0
        if not self.length_min <= length <= self.length_max:
            raise ValueError(
                f'length {length * 1e3:.1f} mm is outside the force surface fit '
                f'[{self.length_min * 1e3:.1f}, {self.length_max * 1e3:.1f}] mm'
            )
        gain = self.force_gain(length)
        if gain <= MIN_FORCE_GAIN:
            raise ValueError(
                f'length {length * 1e3:.1f} mm: force no longer grows with pressure '
                f'(dF/dp = {gain:.3g} N/Pa), no pressure gives {force:.3g} N'
            )
        pressure = (force - self.b0 - self.b2 * length - self.b4 * length * length) / gain
        return max(0.0, pressure)


@dataclass(frozen=True)
class SurfaceFit:
    surface: ForceSurface
    residuals: FloatArray  # N
    r_squared: float

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def max_residual(self) -> float:
        """Largest absolute residual, N."""
        return float(np.max(np.abs(self.residuals)))


def fit_force_surface(
    pressures: Sequence[float] | FloatArray,
    lengths: Sequence[float] | FloatArray,
    forces: Sequence[float] | FloatArray,
) -> SurfaceFit:
    """Least-squares fit of 2019 Eq 3 to (pressure Pa, length m, force N) samples."""
    p = array('pressures', pressures, 'Pa', min_size=5)
    length = array('lengths', lengths, 'm', min_size=5)
    f = array('forces', forces, 'N', min_size=5)
    if not p.shape == length.shape == f.shape:
        raise ValueError('pressures, lengths and forces must have the same size')
    design = np.column_stack([np.ones_like(p), p, length, p * length, length**2])
    if np.linalg.matrix_rank(design) < 5:
        raise ValueError('samples must vary in both pressure (Pa) and length (m) to fit Eq 3')
    coef, *_ = np.linalg.lstsq(design, f, rcond=None)
    residuals = f - design @ coef
    total = float(np.sum((f - f.mean()) ** 2))
    r_squared = 1.0 - float(np.sum(residuals**2)) / total if total > 0.0 else 1.0
    b0, b1, b2, b3, b4 = (float(c) for c in coef)
    surface = ForceSurface(
        b0, b1, b2, b3, b4, length_min=float(length.min()), length_max=float(length.max())
    )
    return SurfaceFit(surface=surface, residuals=residuals, r_squared=r_squared)


def table_ii_samples(actuator: int, points: int = 41) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Sample 2018 Table II's polynomial curves of one actuator as (pressure, length, force).

    Strain is contraction over the 120 mm rest length, from 0 (120 mm) to 1/3 (80 mm), the span
    the actuators were cycled over (2018 §IV-B).
    """
    if actuator not in TABLE_II:
        raise ValueError(f'actuator must be one of 1..4, got {actuator!r}')
    strain = np.linspace(*TABLE_II_STRAIN_RANGE, points)
    length = TABLE_II_ACTUATOR_LENGTH * (1.0 - strain)
    pressures, lengths, forces = [], [], []
    for pressure, b0, b1, b2 in TABLE_II[actuator]:
        pressures.append(np.full_like(strain, pressure))
        lengths.append(length)
        forces.append(b0 * strain**2 + b1 * strain + b2)
    return np.concatenate(pressures), np.concatenate(lengths), np.concatenate(forces)


def fit_table_ii(actuator: int) -> SurfaceFit:
    """Fit the 2019 Eq 3 surface to a 2018 Table II actuator's curves (docs/design.md §5)."""
    return fit_force_surface(*table_ii_samples(actuator))
