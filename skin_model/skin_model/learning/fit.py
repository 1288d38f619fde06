"""Least-squares lines over a sliding window and the creep a held bend's lines extrapolate to."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.validation import finite, positive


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
        return remaining_distance(self.last, self.final)

    @property
    def magnitude(self) -> float:
        """|kappa_final|, 1/m (2019 Eq 2)."""
        return math.hypot(*self.final)


def remaining_distance(last: tuple[float, float], final: tuple[float, float]) -> float:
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
    return window_convergence(lines, creep_time)


def window_convergence(lines: WindowLines, creep_time: float) -> Convergence:
    """Extrapolate the creep of the (kappa_x, kappa_y) lines of a window."""
    last, final, slope = line_ends(lines, lines.samples[-1][0], creep_time)
    return Convergence(last, final, slope, window_band(lines))


def line_ends(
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


def window_band(lines: WindowLines) -> float:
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
