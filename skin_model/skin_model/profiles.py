"""Curvature reference profiles: steps, the staircase of 2019 Fig 5, a sine and CSV tables."""

from __future__ import annotations

from collections.abc import Sequence
import csv
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Protocol

from skin_model.validation import finite, non_negative, positive

#: Default staircase of 2019 Fig 5: each axis in turn steps up to +2 steps, down through zero to
#: -2 steps and back, holding each level. 0.75 1/m steps keep the largest bend (1.5 1/m) inside
#: what Smooth-Sil 935 reaches at 25 psi (about 2 1/m); Fig 5 itself is not given as numbers.
STAIRCASE_STEP = 0.75  # 1/m
STAIRCASE_LEVELS = 2
STAIRCASE_DWELL = 4.0  # s
PROFILES = ('staircase', 'steps', 'sine', 'csv')


class Profile(Protocol):
    """A reference (kappa_x, kappa_y) in 1/m as a function of time since its start, in s."""

    @property
    def duration(self) -> float:
        """Length of the profile, s; after it the last value holds."""

    def at(self, t: float) -> tuple[float, float]:
        """Return the reference at ``t`` s after the start."""


@dataclass(frozen=True)
class TableProfile:
    """
    A reference given as (t, kappa_x, kappa_y) points, held (steps) or interpolated.

    The first point is at t = 0; times increase strictly. Held: each value holds until the next
    point, and the last for ``hold`` s more. Interpolated: linear between points.
    """

    points: tuple[tuple[float, float, float], ...]
    interpolate: bool = False
    hold: float = 0.0

    def __post_init__(self) -> None:
        if not self.points:
            raise ValueError('a profile needs at least one (t, kappa_x, kappa_y) point')
        previous = -math.inf
        for index, (t, kx, ky) in enumerate(self.points):
            finite(f'points[{index}].t', t, 's')
            finite(f'points[{index}].kappa_x', kx, '1/m')
            finite(f'points[{index}].kappa_y', ky, '1/m')
            if index == 0 and t != 0.0:
                raise ValueError(f'points[0].t must be 0 s, got {t:g} s')
            if t <= previous:
                raise ValueError(f'points[{index}].t = {t:g} s does not follow '
                                 f'{previous:g} s: times must increase')
            previous = t
        non_negative('hold', self.hold, 's')

    @property
    def duration(self) -> float:
        return self.points[-1][0] + self.hold

    def at(self, t: float) -> tuple[float, float]:
        points = self.points
        if t <= 0.0:
            return points[0][1], points[0][2]
        low, high = 0, len(points) - 1
        if t >= points[high][0]:
            return points[high][1], points[high][2]
        while high - low > 1:  # the last point at or before t
            middle = (low + high) // 2
            if points[middle][0] <= t:
                low = middle
            else:
                high = middle
        t0, x0, y0 = points[low]
        if not self.interpolate:
            return x0, y0
        t1, x1, y1 = points[low + 1]
        share = (t - t0) / (t1 - t0)
        return x0 + share * (x1 - x0), y0 + share * (y1 - y0)


@dataclass(frozen=True)
class SineProfile:
    """kappa_x = a_x sin(2 pi t / T), kappa_y = a_y sin(2 pi t / T + phase), for ``span`` s."""

    amplitude_x: float  # 1/m
    amplitude_y: float  # 1/m
    period: float  # s
    span: float  # s
    phase: float = math.pi / 2.0  # rad, of kappa_y after kappa_x: a circle by default

    def __post_init__(self) -> None:
        finite('amplitude_x', self.amplitude_x, '1/m')
        finite('amplitude_y', self.amplitude_y, '1/m')
        positive('period', self.period, 's')
        positive('duration', self.span, 's')
        finite('phase', self.phase, 'rad')

    @property
    def duration(self) -> float:
        return self.span

    def at(self, t: float) -> tuple[float, float]:
        angle = 2.0 * math.pi * min(max(t, 0.0), self.span) / self.period
        return (self.amplitude_x * math.sin(angle),
                self.amplitude_y * math.sin(angle + self.phase))


def staircase(
    step: float = STAIRCASE_STEP,
    levels: int = STAIRCASE_LEVELS,
    dwell: float = STAIRCASE_DWELL,
    axes: Sequence[str] = ('x', 'y'),
) -> TableProfile:
    """
    Build the staircase of 2019 Fig 5: per axis +1..+levels, back through 0 to -levels, to 0.

    Each level is ``step`` 1/m apart and held ``dwell`` s; the profile starts with ``dwell`` s at
    rest and ends on a last hold at rest.
    """
    step = positive('step', step, '1/m')
    dwell = positive('dwell', dwell, 's')
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 1:
        raise ValueError(f'levels must be an integer >= 1, got {levels!r}')
    for axis in axes:
        if axis not in ('x', 'y'):
            raise ValueError(f"axes must name 'x' or 'y', got {axis!r}")
    up = list(range(1, levels + 1))
    cycle = up + up[-2::-1] + [0] + [-n for n in up] + [-n for n in up[-2::-1]] + [0]
    points = [(0.0, 0.0, 0.0)]
    for axis in axes:
        for level in cycle:
            value = level * step
            points.append((len(points) * dwell, value if axis == 'x' else 0.0,
                           value if axis == 'y' else 0.0))
    return TableProfile(tuple(points), hold=dwell)


def steps(points: Sequence[Sequence[float]], hold: float = 0.0) -> TableProfile:
    """Build a held reference through explicit (t, kappa_x, kappa_y) points."""
    return TableProfile(tuple(_point(p, f'points[{i}]') for i, p in enumerate(points)),
                        hold=hold)


def _point(values: Sequence[float], where: str) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f'{where} must be (t s, kappa_x 1/m, kappa_y 1/m), got {list(values)}')
    return (finite(f'{where}.t', values[0], 's'), finite(f'{where}.kappa_x', values[1], '1/m'),
            finite(f'{where}.kappa_y', values[2], '1/m'))


def read_csv(path: str | Path, interpolate: bool = False) -> TableProfile:
    """
    Read a reference from a CSV file of rows t (s), kappa_x (1/m), kappa_y (1/m).

    A first row that is not numbers is taken as a header. Errors name the file and the line.
    """
    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ValueError(f'{source}: cannot read file ({error.strerror})') from None
    rows = [row for row in csv.reader(text.splitlines()) if any(cell.strip() for cell in row)]
    points = []
    for number, row in enumerate(rows, start=1):
        try:
            values = [float(cell) for cell in row]
        except ValueError:
            if number == 1:
                continue  # a header
            raise ValueError(f'{source}: line {number}: expected numbers t (s), kappa_x (1/m), '
                             f'kappa_y (1/m), got {row}') from None
        try:
            points.append(_point(values, f'line {number}'))
        except ValueError as error:
            raise ValueError(f'{source}: {error}') from None
    if not points:
        raise ValueError(f'{source}: no (t, kappa_x, kappa_y) rows')
    try:
        return TableProfile(tuple(points), interpolate=interpolate)
    except ValueError as error:
        raise ValueError(f'{source}: {error}') from None


@dataclass(frozen=True)
class Scaled:
    """Another profile times a factor (a stack's segments following one shape at other sizes)."""

    profile: Profile
    factor: float

    def __post_init__(self) -> None:
        finite('factor', self.factor, '1')

    @property
    def duration(self) -> float:
        return self.profile.duration

    def at(self, t: float) -> tuple[float, float]:
        kx, ky = self.profile.at(t)
        return self.factor * kx, self.factor * ky
