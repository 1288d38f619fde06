"""Segment geometry from the skin at rest: radius (2019 Eq 4) and length (2019 §V-A)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from skin_model.validation import array, FloatArray, non_negative, positive


@dataclass(frozen=True)
class SkinStretch:
    """
    The skin's unobserved stretch Delta_skin as a spring of the circumference (2019 §V-A).

    Delta_skin = ratio * max(0, C - reference_circumference): the paper measured 0, 8 and 16 mm on
    35, 40 and 45 mm diameter segments, a straight line with ratio 16 / (10 pi) = 0.509.
    """

    ratio: float = 16.0 / (10.0 * math.pi)
    reference_circumference: float = math.pi * 0.035  # m

    def __post_init__(self) -> None:
        non_negative('ratio', self.ratio, '(m/m)')
        if self.ratio >= 1.0:
            raise ValueError(f'ratio must be < 1 (m/m), got {self.ratio}')
        positive('reference_circumference', self.reference_circumference, 'm')

    def delta(self, radius: float) -> float:
        """Delta_skin (m) on a segment of ``radius`` (m)."""
        radius = positive('radius', radius, 'm')
        return self.ratio * max(0.0, 2.0 * math.pi * radius - self.reference_circumference)


def horizontal_length(radius: float, tab_length: float, stretch: SkinStretch) -> float:
    """Length (m) of the horizontal sensors on a segment of ``radius``: 2019 Eq 4 solved for l."""
    return 2.0 * math.pi * radius - tab_length - stretch.delta(radius)


def radius_from_horizontal(
    horizontal_lengths: Sequence[float] | FloatArray, tab_length: float, stretch: SkinStretch
) -> float:
    """
    Segment radius (m) from the horizontal sensor lengths: 2019 Eq 4, r = (l_h + c + D)/(2 pi).

    Delta_skin depends on r itself; with the spring model Eq 4 has the closed form
    r = (l_h + c - k C0) / (2 pi (1 - k)) once the skin is stretched (C > C0).
    """
    values = array('horizontal_lengths', horizontal_lengths, 'm')
    for index, value in enumerate(values):
        positive(f'horizontal_lengths[{index}]', float(value), 'm')
    tab_length = non_negative('tab_length', tab_length, 'm')
    circumference = float(np.mean(values)) + tab_length
    if circumference <= stretch.reference_circumference:
        return circumference / (2.0 * math.pi)
    k, c0 = stretch.ratio, stretch.reference_circumference
    return (circumference - k * c0) / (2.0 * math.pi * (1.0 - k))


@dataclass(frozen=True)
class RestGeometry:
    radius: float  # m
    length: float  # m, mean of the vertical rest lengths
    rest_lengths: tuple[float, float, float, float]  # m


def rest_geometry(
    vertical_samples: FloatArray,
    horizontal_samples: FloatArray,
    tab_length: float,
    stretch: SkinStretch,
) -> RestGeometry:
    """
    Measure the geometry from sensor lengths sampled at rest (2019 §V-A).

    Each vertical sensor keeps its own rest length and l_seg is their mean; r comes from Eq 4
    on the horizontal mean.

    ``vertical_samples`` is (n, 4) and ``horizontal_samples`` (n, 2), in m.
    """
    vertical = np.asarray(vertical_samples, dtype=np.float64)
    horizontal = np.asarray(horizontal_samples, dtype=np.float64)
    if vertical.ndim != 2 or vertical.shape[1] != 4 or vertical.shape[0] < 1:
        raise ValueError(f'vertical_samples must have shape (n, 4) in m, got {vertical.shape}')
    if horizontal.ndim != 2 or horizontal.shape[1] != 2 or horizontal.shape[0] < 1:
        raise ValueError(f'horizontal_samples must have shape (n, 2) in m, got {horizontal.shape}')
    if not (np.all(np.isfinite(vertical)) and np.all(np.isfinite(horizontal))):
        raise ValueError('rest samples must be finite (m)')
    rest = vertical.mean(axis=0)
    for index, value in enumerate(rest):
        positive(f'rest_lengths[{index}]', float(value), 'm')
    radius = radius_from_horizontal(horizontal.mean(axis=0), tab_length, stretch)
    return RestGeometry(
        radius=radius,
        length=float(rest.mean()),
        rest_lengths=(float(rest[0]), float(rest[1]), float(rest[2]), float(rest[3])),
    )
