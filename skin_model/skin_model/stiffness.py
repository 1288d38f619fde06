"""Bending stiffness and elastic modulus from force and curvature (2019 Eq 2; 2018 Eqs 3-4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.validation import array, FloatArray, non_negative, positive

#: Curvatures below this (1/m) are too small to divide by: noise would dominate K_b.
MIN_CURVATURE = 0.3


def bending_stiffness(
    radius: float, force: float, curvature: float, min_curvature: float = MIN_CURVATURE
) -> float:
    """K_b = r F / kappa in N m^2 (2019 Eq 2, 2018 Eq 3)."""
    radius = positive('radius', radius, 'm')
    force = non_negative('force', force, 'N')
    curvature = positive('curvature', curvature, '1/m')
    if curvature < min_curvature:
        raise ValueError(
            f'curvature {curvature:.3g} 1/m is below {min_curvature:g} 1/m: too small to divide by'
        )
    return radius * force / curvature


def second_moment_solid(radius: float) -> float:
    """I = pi r^4 / 4 (m^4) of a solid circular section."""
    radius = positive('radius', radius, 'm')
    return math.pi * radius**4 / 4.0


def second_moment_hollow(outer_radius: float, inner_radius: float) -> float:
    """I = pi (ro^4 - ri^4) / 4 (m^4) of a tube, such as the 2018 polyethylene foam cylinder."""
    outer_radius = positive('outer_radius', outer_radius, 'm')
    inner_radius = non_negative('inner_radius', inner_radius, 'm')
    if inner_radius >= outer_radius:
        raise ValueError(
            f'inner_radius ({inner_radius:g} m) must be smaller than '
            f'outer_radius ({outer_radius:g} m)'
        )
    return math.pi * (outer_radius**4 - inner_radius**4) / 4.0


def elastic_modulus(bending_stiffness: float, second_moment: float) -> float:
    """E = K_b / I in Pa (2018 Eq 4)."""
    bending_stiffness = non_negative('bending_stiffness', bending_stiffness, 'N m^2')
    second_moment = positive('second_moment', second_moment, 'm^4')
    return bending_stiffness / second_moment


@dataclass(frozen=True)
class SampleStatistics:
    mean: float
    std: float  # sample standard deviation (n - 1)
    ci95: (
        float  # half width of the 95 % confidence interval of the mean (Student t); inf for n = 1
    )
    count: int


def sample_statistics(samples: Sequence[float] | FloatArray) -> SampleStatistics:
    """Mean, std and 95 % confidence half-width of the mean (2019 §V-B: mean +/- std)."""
    values = array('samples', samples, '(sample units)')
    count = int(values.size)
    mean = float(values.mean())
    if count == 1:
        return SampleStatistics(mean=mean, std=0.0, ci95=math.inf, count=1)
    std = float(values.std(ddof=1))
    return SampleStatistics(mean=mean, std=std, ci95=ci95_half_width(std, count), count=count)


def ci95_half_width(std: float, count: int) -> float:
    """
    Half width of the 95 % confidence interval of a mean: t(0.975, n - 1) std / sqrt(n).

    ``std`` is the sample standard deviation (n - 1) of ``count`` samples; inf for one sample
    (a learned model states only K_b, its std and n, and this gives its interval back).
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f'count must be an integer >= 1 (samples), got {count!r}')
    std = non_negative('std', std, '(sample units)')
    if count == 1:
        return math.inf
    # Student's t quantile from scipy.special (the function scipy.stats.t.ppf calls), imported
    # here: every node imports this module (through skin_model.skin), few call this, and
    # scipy.stats alone takes half a second to import.
    from scipy.special import stdtrit

    return float(stdtrit(count - 1, 0.975)) * std / math.sqrt(count)
