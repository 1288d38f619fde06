"""Capacitive strain sensor calibration IC = a0 * l + a1 (2019 §IV-A; 2018 §IV-A, Table I)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from skin_model.validation import array, finite, FloatArray, positive


@dataclass(frozen=True)
class SensorCalibration:
    """
    Linear response of one sensor: counts = a0 * length + a1, valid on [linear_min, linear_max].

    ``gauge_length`` is the unstretched active length. Below ``linear_min`` the sensor is slack (or
    not in its linear region, 2018 §IV-C) and above ``linear_max`` it saturates; readings outside
    the range are never turned into lengths for estimation.
    """

    a0: float  # IC per m
    a1: float  # IC
    gauge_length: float  # m
    linear_min: float  # m
    linear_max: float  # m

    def __post_init__(self) -> None:
        positive('a0', self.a0, 'IC/m')
        finite('a1', self.a1, 'IC')
        positive('gauge_length', self.gauge_length, 'm')
        positive('linear_min', self.linear_min, 'm')
        positive('linear_max', self.linear_max, 'm')
        if self.linear_max <= self.linear_min:
            raise ValueError(
                f'linear_max ({self.linear_max:g} m) must exceed '
                f'linear_min ({self.linear_min:g} m)'
            )

    @classmethod
    def from_strain_percent(
        cls,
        a0_per_percent: float,
        a1: float,
        gauge_length: float,
        linear_strain: tuple[float, float] = (0.10, 0.60),
    ) -> SensorCalibration:
        """
        Convert a 2018 Table I fit, IC = a0 * strain[%] + a1, to IC = a0' * l + a1'.

        Strain is read as percent of the unstretched gauge length (docs/design.md §5). The linear
        region starts at 10 % strain (2018 §IV-C) and, by our reading, ends at 60 %, past the 50 %
        the characterisation reached (95-120 mm on an 80 mm gauge, 2019 §IV-A).
        """
        positive('gauge_length', gauge_length, 'm')
        slope = 100.0 * a0_per_percent / gauge_length
        low, high = linear_strain
        return cls(
            a0=slope,
            a1=a1 - 100.0 * a0_per_percent,
            gauge_length=gauge_length,
            linear_min=gauge_length * (1.0 + low),
            linear_max=gauge_length * (1.0 + high),
        )

    def counts(self, length: float) -> float:
        """Instruction cycles the sensor gives at ``length`` (m)."""
        return self.a0 * length + self.a1

    def length(self, counts: float) -> float:
        """Length (m) a reading of ``counts`` IC stands for (the inverse fit)."""
        return (counts - self.a1) / self.a0

    def in_range(self, length: float) -> bool:
        """Tell whether ``length`` is finite and inside the calibrated linear region."""
        return math.isfinite(length) and self.linear_min <= length <= self.linear_max

    @property
    def counts_range(self) -> tuple[float, float]:
        """The IC readings that map into the linear region."""
        return self.counts(self.linear_min), self.counts(self.linear_max)


@dataclass(frozen=True)
class SensorFit:
    calibration: SensorCalibration
    residuals: FloatArray  # IC, counts minus fit
    r_squared: float

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def max_residual(self) -> float:
        """Largest absolute residual, IC."""
        return float(np.max(np.abs(self.residuals)))

    @property
    def length_residuals(self) -> FloatArray:
        """The residuals as lengths (m): how far the fit reads each sample from its length."""
        return self.residuals / self.calibration.a0


def fit_sensor_calibration(
    lengths: Sequence[float] | FloatArray,
    counts: Sequence[float] | FloatArray,
    gauge_length: float,
) -> SensorFit:
    """
    Least-squares fit of IC = a0 * l + a1 to characterisation samples (2019 §IV-A).

    The calibrated range is the span of the sampled lengths: the fit is not trusted outside it.
    """
    x = array('lengths', lengths, 'm', min_size=2)
    y = array('counts', counts, 'IC', min_size=2)
    if x.shape != y.shape:
        raise ValueError(f'lengths and counts must have the same size, got {x.size} and {y.size}')
    if np.ptp(x) <= 0.0:
        raise ValueError('lengths must span more than one value (m) to fit a slope')
    design = np.column_stack([x, np.ones_like(x)])
    (a0, a1), *_ = np.linalg.lstsq(design, y, rcond=None)
    residuals = y - design @ np.array([a0, a1])
    total = float(np.sum((y - y.mean()) ** 2))
    r_squared = 1.0 - float(np.sum(residuals**2)) / total if total > 0.0 else 1.0
    calibration = SensorCalibration(
        a0=float(a0),
        a1=float(a1),
        gauge_length=gauge_length,
        linear_min=float(x.min()),
        linear_max=float(x.max()),
    )
    return SensorFit(calibration=calibration, residuals=residuals, r_squared=r_squared)
