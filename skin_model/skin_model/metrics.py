"""
Control performance from time series: error per second (2019 Fig 5e), RMS, settling, overshoot.

Series are arrays of times t (s, increasing) with (kappa_x, kappa_y) rows in 1/m: the reference
and the measured curvature at the same times (``hold`` puts a series onto other times). The error
is the distance between the two in the (kappa_x, kappa_y) plane.

- error per second: the time average of the error, the integral of |e| dt over the run divided by
  its duration (1/m); what 2019 Fig 5e plots per controller.
- settling time (2019 Table II): per reference step, the time after the step from which the
  measured curvature stays within a band around the value it settles at (the mean over the last
  quarter of the step's dwell) until the next step. The band is 10 % of the step size, and never
  narrower than 0.05 1/m (the estimator's noise). A steady error does not delay settling: that is
  what error per second measures. A response that never stays in the band is censored at the
  step's dwell (until the next reference change or the run's end): it settled later than that, if
  ever. The run's mean and median include such steps at their dwell, so a controller that never
  settles cannot look faster than one that settles slowly; with any step censored the mean is a
  lower bound of the true one. ``settled`` says how many steps did settle.
- overshoot: how far the response went past that final value in the step's direction, as a
  fraction of the step size.
- loop latency: per control period, from a curvature sample's publication to that of the
  controller output computed from it (which carries the sample's stamp), ms; its median, 99th
  percentile (nearest rank) and maximum. A late command is one later than the control period.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from skin_model.validation import array

FloatArray = NDArray[np.float64]
#: Settling band: this fraction of the step size, and at least MIN_BAND.
BAND_FRACTION = 0.10
MIN_BAND = 0.05  # 1/m
#: The final value of a step is the mean over this last fraction of its dwell.
FINAL_FRACTION = 0.25
#: Reference changes smaller than this are not steps (1/m); dwells shorter are not judged (s).
MIN_STEP = 0.05
MIN_DWELL = 0.5


def _series(name: str, values: Sequence[Sequence[float]] | FloatArray, size: int) -> FloatArray:
    result = np.asarray(values, dtype=np.float64)
    if result.shape != (size, 2):
        raise ValueError(f'{name} must be {size} rows of (kappa_x, kappa_y) in 1/m, got shape '
                         f'{result.shape}')
    if not np.all(np.isfinite(result)):
        raise ValueError(f'{name} must be finite (1/m)')
    return result


def _times(t: Sequence[float] | FloatArray) -> FloatArray:
    times = array('t', t, 's', min_size=2)
    if np.any(np.diff(times) <= 0.0):
        raise ValueError('t must increase strictly (s)')
    return times


def hold(
    t_source: Sequence[float] | FloatArray,
    values: Sequence[Sequence[float]] | FloatArray,
    t: Sequence[float] | FloatArray,
) -> FloatArray:
    """Zero-order hold of ``values`` (rows at ``t_source``) at the times ``t``."""
    source = _times(t_source)
    rows = _series('values', values, len(source))
    query = np.asarray(t, dtype=np.float64)
    index = np.searchsorted(source, query, side='right') - 1
    return rows[np.clip(index, 0, len(source) - 1)]


def error_norms(
    reference: Sequence[Sequence[float]] | FloatArray,
    measured: Sequence[Sequence[float]] | FloatArray,
) -> FloatArray:
    ref = np.asarray(reference, dtype=np.float64)
    meas = _series('measured', measured, len(ref))
    ref = _series('reference', ref, len(meas))
    return np.asarray(np.hypot(ref[:, 0] - meas[:, 0], ref[:, 1] - meas[:, 1]))


def error_per_second(
    t: Sequence[float] | FloatArray,
    reference: Sequence[Sequence[float]] | FloatArray,
    measured: Sequence[Sequence[float]] | FloatArray,
) -> float:
    """Return the time average of |reference - measured| over the run, 1/m (2019 Fig 5e)."""
    times = _times(t)
    errors = error_norms(_series('reference', reference, len(times)),
                         _series('measured', measured, len(times)))
    area = float(np.sum(0.5 * (errors[1:] + errors[:-1]) * np.diff(times)))
    return area / float(times[-1] - times[0])


def rms_error(
    reference: Sequence[Sequence[float]] | FloatArray,
    measured: Sequence[Sequence[float]] | FloatArray,
) -> float:
    errors = error_norms(reference, measured)
    return float(np.sqrt(np.mean(errors * errors)))


@dataclass(frozen=True)
class StepResponse:
    start: float  # s, when the reference stepped
    end: float  # s, when it stepped again (or the run ended)
    previous: tuple[float, float]  # 1/m, the reference before
    target: tuple[float, float]  # 1/m, the reference after
    final: tuple[float, float]  # 1/m, what the response settled at (mean of the last quarter)
    settling_time: float  # s after the step; NaN when it never stayed in the band
    overshoot: float  # fraction of the step size past the final value, >= 0
    steady_error: float  # 1/m, |target - final|
    #: s from the step to the next reference change (or the run's end): how long it had to settle.
    dwell: float

    @property
    def settled(self) -> bool:
        return math.isfinite(self.settling_time)

    @property
    def censored_settling_time(self) -> float:
        """The settling time, s; the dwell for a step that never settled (censored there)."""
        return self.settling_time if self.settled else self.dwell

    @property
    def size(self) -> float:
        return math.hypot(self.target[0] - self.previous[0], self.target[1] - self.previous[1])

    @property
    def band(self) -> float:
        return max(BAND_FRACTION * self.size, MIN_BAND)


def step_responses(
    t: Sequence[float] | FloatArray,
    reference: Sequence[Sequence[float]] | FloatArray,
    measured: Sequence[Sequence[float]] | FloatArray,
) -> list[StepResponse]:
    """Every step of the reference that is at least MIN_STEP and held at least MIN_DWELL."""
    times = _times(t)
    ref = _series('reference', reference, len(times))
    meas = _series('measured', measured, len(times))
    changes = np.nonzero(np.hypot(*np.diff(ref, axis=0).T) > 1e-12)[0] + 1
    bounds = [*changes.tolist(), len(times)]
    responses = []
    for begin, stop in zip(bounds[:-1], bounds[1:], strict=True):
        start, end = float(times[begin]), float(times[stop - 1])
        dwell = float(times[min(stop, len(times) - 1)]) - start
        previous, target = ref[begin - 1], ref[begin]
        size = float(np.hypot(*(target - previous)))
        if size < MIN_STEP or end - start < MIN_DWELL:
            continue
        window = times[begin:stop]
        response = meas[begin:stop]
        tail = window >= end - FINAL_FRACTION * (end - start)
        final = response[tail].mean(axis=0)
        band = max(BAND_FRACTION * size, MIN_BAND)
        outside = np.nonzero(np.hypot(*(response - final).T) > band)[0]
        if len(outside) == 0:
            settling = 0.0
        elif outside[-1] + 1 < len(window):
            settling = float(window[outside[-1] + 1] - start)
        else:
            settling = math.nan
        direction = (target - previous) / size
        overshoot = max(0.0, float(np.max((response - final) @ direction))) / size
        responses.append(StepResponse(
            start, end, (float(previous[0]), float(previous[1])),
            (float(target[0]), float(target[1])), (float(final[0]), float(final[1])),
            settling, overshoot, float(np.hypot(*(target - final))), dwell,
        ))
    return responses


@dataclass(frozen=True)
class ControlMetrics:
    duration: float  # s
    error_per_second: float  # 1/m
    rms_error: float  # 1/m
    steps: tuple[StepResponse, ...]

    @property
    def settled(self) -> tuple[StepResponse, ...]:
        """The steps that settled within their dwell (``len(settled)/len(steps)`` settled)."""
        return tuple(s for s in self.steps if s.settled)

    @property
    def censored_settling_times(self) -> tuple[float, ...]:
        """Every step's settling time, s; a step that never settled counts at its dwell."""
        return tuple(s.censored_settling_time for s in self.steps)

    @property
    def settling_time(self) -> float:
        """
        Censored mean settling time over every step, s (NaN without steps).

        A step that never settled counts at its dwell (it settled later, if ever), so with any
        such step this is a lower bound of the true mean; ``settled`` says how many did settle.
        """
        times = self.censored_settling_times
        return float(np.mean(times)) if times else math.nan

    @property
    def settling_time_median(self) -> float:
        """Censored median settling time over every step, s (NaN without steps), as the mean."""
        times = self.censored_settling_times
        return float(np.median(times)) if times else math.nan

    @property
    def settling_time_std(self) -> float:
        """Sample standard deviation of the censored settling times, s (NaN under two steps)."""
        times = self.censored_settling_times
        return float(np.std(times, ddof=1)) if len(times) > 1 else math.nan

    @property
    def overshoot(self) -> float:
        """Largest overshoot of any step, fraction of its size."""
        return max((s.overshoot for s in self.steps), default=math.nan)

    @property
    def steady_error(self) -> float:
        """Largest |reference - settled value| of any step, 1/m."""
        return max((s.steady_error for s in self.steps), default=math.nan)


def control_metrics(
    t: Sequence[float] | FloatArray,
    reference: Sequence[Sequence[float]] | FloatArray,
    measured: Sequence[Sequence[float]] | FloatArray,
) -> ControlMetrics:
    """Every figure above for one run."""
    times = _times(t)
    return ControlMetrics(
        duration=float(times[-1] - times[0]),
        error_per_second=error_per_second(times, reference, measured),
        rms_error=rms_error(reference, measured),
        steps=tuple(step_responses(times, reference, measured)),
    )


@dataclass(frozen=True)
class Latency:
    """Sample-to-command latency of a control run, ms."""

    count: int  # control periods paired with their sample
    median: float
    p99: float  # nearest rank: the value 99 % of the periods do not exceed
    maximum: float


def percentile(values: Sequence[float], fraction: float) -> float:
    """Return the nearest-rank ``fraction`` quantile of ``values`` (NaN when empty)."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f'fraction must lie in [0, 1], got {fraction}')
    ordered = sorted(values)
    if not ordered:
        return math.nan
    return float(ordered[math.floor(fraction * (len(ordered) - 1))])


def loop_latency(samples: Mapping[int, int],
                 outputs: Iterable[tuple[int, int]]) -> Latency | None:
    """
    Return the loop latency of a run, or None when no output pairs with a sample.

    ``samples`` maps each curvature sample's stamp to its publication time; ``outputs`` are
    (stamp, publication time) of the controller outputs, each carrying the stamp of the sample
    it was computed from; all ns, on one clock (the publishers' source timestamps).
    """
    latencies = [(published - samples[stamp]) * 1e-6 for stamp, published in outputs
                 if stamp in samples]
    if not latencies:
        return None
    return Latency(len(latencies), float(np.median(latencies)), percentile(latencies, 0.99),
                   max(latencies))
