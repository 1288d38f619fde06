"""The estimator's replay: its curvature from the recorded raw samples and pressures."""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections import Counter
from collections.abc import Sequence
import math

from skin_bag.recording import Sample, SegmentStreams, Session
from skin_bag.replay.nodes import node_name, recorded_parameters
from skin_bag.replay.results import Comparison, EstimatorReplay
from skin_model.estimation import (
    Estimate,
    RestMeasurements,
    SegmentEstimator,
)
from skin_model.geometry import RestGeometry
from skin_model.scheduling import NS_PER_S
from skin_model.skin import SegmentSpec
from skin_ros.declarations.estimator_parameters import EstimatorParameters

#: Samples the estimator start is checked over (its first sensors/length messages).
ALIGNMENT_SAMPLES = 20


def _pipeline(session: Session, spec: SegmentSpec, params: EstimatorParameters
              ) -> tuple[SegmentEstimator, RestMeasurements]:
    pipeline = SegmentEstimator(
        spec.skin, spec.curvature_offset,
        alpha=params.alpha,
        offset_mode=params.offset_mode,
        stretch_threshold=params.stretch_threshold,
        stale_timeout=params.stale_timeout,
    )
    measurements = RestMeasurements(
        spec.skin,
        params.geometry_duration,
        min_samples=params.min_geometry_samples,
        rest_pressure=params.rest_pressure,
    )
    return pipeline, measurements


def _timed(session: Session, samples: Sequence[Sample]) -> list[tuple[int, Sample]]:
    """Return the samples that have a sample time, with it (ns)."""
    return [(t, sample) for t, sample in zip(session.times_of(samples), samples, strict=True)
            if t is not None]


def _same_lengths(estimate: Estimate, recorded: Sample) -> bool:
    return all(a == b or (math.isnan(a) and math.isnan(b))
               for a, b in zip(estimate.lengths, recorded.values, strict=True))


def _start_by_lengths(session: Session, spec: SegmentSpec, params: EstimatorParameters,
                      raws: list[tuple[int, Sample]], lengths: list[Sample]) -> int | None:
    """Find the raw sample from which the first recorded sensors/length are reproduced."""
    first = lengths[0].publish_time
    last = bisect_right([s.publish_time for _, s in raws], first)
    check = lengths[:ALIGNMENT_SAMPLES]
    for start in range(last - 1, -1, -1):
        pipeline, _ = _pipeline(session, spec, params)
        for offset, recorded in enumerate(check):
            if start + offset >= len(raws):
                break
            t, raw = raws[start + offset]
            if not _same_lengths(pipeline.update(raw.values, t * 1e-9), recorded):
                break
        else:
            return start
    return None


def _start_by_geometry(session: Session, spec: SegmentSpec, params: EstimatorParameters,
                       raws: list[tuple[int, Sample]], geometry: Sample) -> int | None:
    """
    Find the raw sample from which the recorded start-up geometry is measured again exactly.

    The estimator publishes its geometry on the sample that closes the window, so the window
    opened about one geometry_duration of sample time before the last raw sample published before
    the geometry: the candidates nearest that are tried first.
    """
    last = bisect_right([s.publish_time for _, s in raws], geometry.publish_time) - 1
    if last < 0:
        return None
    duration = round(params.geometry_duration * NS_PER_S)
    times = [t for t, _ in raws]
    predicted = bisect_right(times, times[last] - duration) - 1
    candidates = sorted(range(last + 1), key=lambda k: abs(k - predicted))[:4 * ALIGNMENT_SAMPLES]
    wanted = geometry.values[:6]
    for start in candidates:
        pipeline, measurements = _pipeline(session, spec, params)
        for t, raw in raws[start:last + 1]:
            estimate = pipeline.update(raw.values, t * 1e-9)
            outcome = measurements.sample(pipeline, estimate, t * 1e-9)
            if outcome is not None and outcome.geometry is not None:
                g = outcome.geometry
                if (g.radius, g.length, *g.rest_lengths) == wanted:
                    return start
                break
    return None


def _estimator_start(session: Session, spec: SegmentSpec, params: EstimatorParameters,
                     raws: list[tuple[int, Sample]], segment: SegmentStreams) -> tuple[int, bool]:
    """
    Find the raw sample the recorded estimator began with: (index, found).

    Only from there are its outputs reproduced exactly (a filter restarts on its first sample, the
    start-up geometry averages the window its first sane sample opens). Found by its first
    sensors/length when they are in the bag, else by its start-up geometry; otherwise the first
    sample with a time is taken.
    """
    start = None
    if segment.lengths:
        start = _start_by_lengths(session, spec, params, raws, segment.lengths)
    if start is None and segment.geometry:
        start = _start_by_geometry(session, spec, params, raws, segment.geometry[0])
    return (start, True) if start is not None else (0, False)


def replay_estimator(session: Session, segment: SegmentStreams) -> EstimatorReplay:
    spec = session.experiment.segment(segment.name)
    estimator = node_name(session, segment, 'estimator')
    params = recorded_parameters(session, estimator, EstimatorParameters)
    raws = [(t, s) for t, s in _timed(session, segment.raw) if len(s.values) == 6]
    start, aligned = _estimator_start(session, spec, params, raws, segment)
    pipeline, measurements = _pipeline(session, spec, params)
    # Without its start, the recorded geometry from where the estimator published it.
    given = None if aligned or not segment.geometry else _recorded_geometry(segment.geometry[0])
    measured = [s for s in segment.pressure if len(s.values) == 4]
    pressure_keys = [s.publish_time for s in measured]
    next_pressure = 0
    geometry = None
    # Two samples can share a stamp (the driver published one plant time twice): in order.
    recorded: dict[int, list[Sample]] = {}
    for item in segment.curvature:
        recorded.setdefault(item.stamp, []).append(item)
    # Between its first and last recorded curvature the live estimator published one for every
    # raw sample it took: one it has none for it never took (its queue overflowed under load),
    # and neither does the replay, which would otherwise filter in what the node never saw.
    live = {stamp: len(items) for stamp, items in recorded.items()}
    first_live = min(live, default=-1)
    last_live = max(live, default=-1)
    # Only at a stamp with more raw samples in the bag than curvatures recorded can a sample be
    # one the node never took: the per-sample bookkeeping is needed there alone.
    raw_counts = Counter(t for t, _ in raws[start:] if first_live <= t <= last_live)
    partial = {t for t, count in raw_counts.items() if count > live.get(t, 0)}
    skipped = 0
    comparison = Comparison()
    # The recorded curvatures of each stamp not matched yet, the next last (popped in order).
    pending = {stamp: items[::-1] for stamp, items in recorded.items()}
    # Each replayed curvature with the recorded sample it matches (output). Replayed samples
    # before the first recorded one (published before the recorder matched the estimator) or
    # after the last (the estimator had stopped) are no difference; those between are samples
    # the live estimator never took (its queue overflowed under load).
    timed: list[tuple[Sample, tuple[float, float]]] = []
    given_at = segment.geometry[0].publish_time if given is not None else 0
    update, take = pipeline.update, measurements.sample
    matched, worst = 0, 0.0
    # What the loop asks on every sample, kept here: only the pipeline's set-up (given geometry)
    # and RestMeasurements.sample change them.
    running = measurements.running
    has_geometry = pipeline.geometry is not None
    for t, raw in raws[start:]:
        if running is not None:
            # The pressures the estimator took before this sample (publish order), which only
            # a rest measurement running takes.
            while (next_pressure < len(measured)
                   and pressure_keys[next_pressure] < raw.publish_time):
                pressure = measured[next_pressure]
                if session.time_of(pressure.publish_time, pressure.log_time) is not None:
                    measurements.pressures(pressure.values)
                next_pressure += 1
        now = t * 1e-9
        if given is not None and raw.publish_time > given_at:
            pipeline.geometry = given
            geometry = (given.radius, given.length)
            given = None
            has_geometry = True
        if has_geometry and t in partial:
            if not live.get(t):
                skipped += 1
                continue
            live[t] -= 1
        estimate = update(raw.values, now)
        kappa = estimate.curvature
        if kappa is not None:
            queue = pending.get(t)
            if queue:
                match = queue.pop()
                values = match.values
                # Comparison.add, inlined: one per sample.
                difference = max(abs(kappa[0] - values[0]), abs(kappa[1] - values[1]))
                matched += 1
                if not difference <= worst:  # larger, or NaN
                    worst = difference if math.isfinite(difference) else math.inf
                timed.append((match, kappa))
            else:
                if first_live <= t <= last_live:
                    comparison.replayed_only += 1
                timed.append((Sample(raw.publish_time, raw.log_time, kappa, t), kappa))
        if not aligned or (running is None and has_geometry):
            continue  # RestMeasurements.sample would do nothing: no measurement, none to begin
        outcome = take(pipeline, estimate, now)
        has_geometry = pipeline.geometry is not None
        if running is None and measurements.running is not None:
            # A measurement began on this sample: it takes the pressures published from now on.
            next_pressure = bisect_left(pressure_keys, raw.publish_time)
        running = measurements.running
        if outcome is not None and outcome.geometry is not None and geometry is None:
            geometry = (outcome.geometry.radius, outcome.geometry.length)
    comparison.matched, comparison.max_difference = matched, worst
    comparison.recorded_only = sum(len(queue) for queue in pending.values())
    recorded_geometry = ((segment.geometry[0].values[0], segment.geometry[0].values[1])
                         if segment.geometry else None)
    return EstimatorReplay(segment.name, start, aligned, len(raws) - start - skipped, comparison,
                           geometry, recorded_geometry, skipped, timed)


def _recorded_geometry(sample: Sample) -> RestGeometry:
    radius, length, r1, r2, r3, r4 = sample.values[:6]
    return RestGeometry(radius=radius, length=length, rest_lengths=(r1, r2, r3, r4))
