"""
``replay``: the estimator, learner and controller code over a bag's streams, offline.

It runs the skin_model objects the nodes run, fed what the nodes were fed and configured as the
bag's /parameter_events say the nodes were, as fast as the CPU allows, and compares what they
give with what the nodes published in the session:

- estimator (per segment): ``SegmentEstimator`` and ``RestMeasurements`` on sensors/raw and
  pressure/measured, each sample at its sample time (skin_bag.session), from the raw sample the
  recorded estimator began with (found by its first sensors/length, which a restarted filter
  gives from one sample alone); the curvature is compared with the recorded curvature, sample by
  sample (by stamp);
- controller (per controller node whose outputs are in the bag, while it was enabled): a
  ``CurvatureController`` on the replayed curvature, the recorded curvature/reference and model,
  periods scheduled by ``PeriodSchedule`` on each curvature sample at the controller's clock (a
  sample after a reference step runs one, unless the node ran none there: then it had not taken
  the step yet); its feedforward and feedback are compared with the recorded ones, period by
  period (the error output's stamp names the sample). The controller's clock is an input the
  bag does not hold outright: where the node ran a period on a sample, its clock and the moment
  it ran are its outputs' stamp and publish time (the reference and model it had are the last
  published before that moment); on the other samples, the /clock before the last one
  published before the sample (the node may not have taken the last yet);
- learner (per segment, for each time the learner held the actuators, actuation/owner): a
  ``LearningSequence`` with the learner's settings and the default goal, started at its first
  command, on the replayed curvature (timed by its stamps, as the learner times it) and the
  recorded pressures (timed by the /clock before them), in publish order, ticked at its check
  rate; its steps and learned K_b are compared with the recorded commands and model.

A learn_geometry request during the session (a service call, not in the bag) is not replayed;
the start-up geometry is. When the bag lacks the raw samples the recorded estimator began with
(a recorder started after it), its recorded geometry is set where it published it instead, and
the replay says so: the filters forget their start within a few samples, the window cannot be
measured again.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import itertools
import math
import time
from typing import Any

from skin_bag.session import Sample, SegmentStreams, Session, SessionError
from skin_model.actuator import ForceSurface
from skin_model.control import (
    ControlModel,
    CurvatureController,
    DEFAULT_KD,
    DEFAULT_KP,
    DEFAULT_RATE,
)
from skin_model.estimation import (
    DEFAULT_GEOMETRY_DURATION,
    DEFAULT_MIN_GEOMETRY_SAMPLES,
    DEFAULT_REST_PRESSURE,
    DEFAULT_STALE_TIMEOUT,
    Estimate,
    RestMeasurements,
    SegmentEstimator,
)
from skin_model.filters import DEFAULT_ALPHA
from skin_model.geometry import RestGeometry
from skin_model.kinematics import STRETCH_THRESHOLD
from skin_model.learning import (
    DEFAULT_SETTLE_TIMEOUT,
    DEFAULT_VENT_PRESSURE,
    Finished,
    LearningSequence,
    plan_steps,
    Readings,
    SequenceSettings,
    SettleCriteria,
    StepStarted,
)
from skin_model.scheduling import NS_PER_S, PeriodSchedule
from skin_model.skin import SegmentSpec

#: The stated tolerances of a replay against its session (README, CI).
CURVATURE_TOLERANCE = 1e-9  # 1/m: the estimator is deterministic given its inputs and times
COMMAND_TOLERANCE = 1.0  # Pa: feedforward and feedback of each period
STIFFNESS_TOLERANCE = 0.02  # fraction of the recorded K_b
#: s: when each learning step began. The learner takes each sample on its own clock as it
#: arrives, which the bag does not hold: a replay times it by its publish time, and a learner
#: lagging on a loaded machine starts its steps up to a few samples later.
STEP_TIME_TOLERANCE = 0.3
#: How many references back a controller's held reference is looked for.
REFERENCE_LOOKBACK = 20
#: Samples the estimator start is checked over (its first sensors/length messages).
ALIGNMENT_SAMPLES = 20


@dataclass
class Comparison:
    """Replayed against recorded values of one stream."""

    matched: int = 0
    max_difference: float = 0.0
    replayed_only: int = 0  # replayed samples with no recorded one
    recorded_only: int = 0  # recorded samples the replay did not give

    def add(self, difference: float) -> None:
        self.matched += 1
        if not math.isfinite(difference):
            difference = math.inf
        self.max_difference = max(self.max_difference, difference)


@dataclass
class EstimatorReplay:
    segment: str
    start_index: int  # the raw sample the recorded estimator began with
    aligned: bool  # its first lengths were reproduced exactly
    samples: int
    curvature: Comparison
    geometry: tuple[float, float] | None  # replayed (radius, length), m
    recorded_geometry: tuple[float, float] | None
    skipped: int  # raw samples the live estimator never took (not replayed either)
    #: Each replayed curvature (kappa_x, kappa_y) 1/m with the sample whose times it carries: the
    #: recorded curvature it matches (when the live estimator published it and when it arrived,
    #: what the controller and learner saw), or, when none matches, one with its raw sample's.
    output: list[tuple[Sample, tuple[float, float]]] = field(default_factory=list, repr=False)


@dataclass
class ControllerReplay:
    node: str
    mode: str
    spans: int
    periods: int
    feedforward: Comparison
    feedback: Comparison
    error: Comparison


@dataclass
class LearnerReplay:
    segment: str
    steps: int
    recorded_steps: int
    step_time: Comparison  # s, replayed minus recorded step starts
    stiffness: float  # N m^2 replayed (NaN when it failed)
    recorded_stiffness: float  # N m^2 from the model the learner published (NaN when none)
    message: str

    @property
    def stiffness_error(self) -> float:
        if not (math.isfinite(self.stiffness) and math.isfinite(self.recorded_stiffness)):
            return math.inf
        return abs(self.stiffness - self.recorded_stiffness) / self.recorded_stiffness


@dataclass
class ReplayResult:
    bag: str
    duration: float  # s of session sampled: its first raw sample to its last
    elapsed: float  # s of CPU time the replay took
    estimators: list[EstimatorReplay]
    controllers: list[ControllerReplay]
    learners: list[LearnerReplay]
    notes: list[str] = field(default_factory=list)

    @property
    def speed(self) -> float:
        """Session time replayed per second of replay (a multiple of real time)."""
        return self.duration / self.elapsed if self.elapsed > 0.0 else math.inf

    def failures(self) -> list[str]:
        """List what is outside the stated tolerances ([] when the replay reproduces it)."""
        out = []
        for e in self.estimators:
            c = e.curvature
            if not e.aligned and e.recorded_geometry is None:
                out.append(f'{e.segment}: the recorded estimator start was not found')
            if c.max_difference > CURVATURE_TOLERANCE or c.recorded_only or not c.matched:
                out.append(f'{e.segment}: curvature differs by up to {c.max_difference:.3g} 1/m '
                           f'over {c.matched} samples ({c.recorded_only} recorded samples not '
                           'replayed)')
        for ctl in self.controllers:
            for name, comparison in (('feedforward', ctl.feedforward),
                                     ('feedback', ctl.feedback)):
                if comparison.max_difference > COMMAND_TOLERANCE or comparison.recorded_only:
                    out.append(f'{ctl.node}: {name} differs by up to '
                               f'{comparison.max_difference:.3g} Pa '
                               f'({comparison.recorded_only} recorded periods unmatched)')
        for learner in self.learners:
            if learner.steps != learner.recorded_steps:
                out.append(f'{learner.segment}: {learner.steps} learning steps replayed, '
                           f'{learner.recorded_steps} recorded')
            if learner.step_time.max_difference > STEP_TIME_TOLERANCE:
                out.append(f'{learner.segment}: a learning step began '
                           f'{learner.step_time.max_difference:.3f} s from the recorded one')
            if learner.stiffness_error > STIFFNESS_TOLERANCE:
                out.append(f'{learner.segment}: K_b {learner.stiffness * 1e3:.2f} kN mm^2 '
                           f'replayed, {learner.recorded_stiffness * 1e3:.2f} recorded')
        return out

    def figures(self) -> dict[str, Any]:
        """Return the comparison as plain data (``replay --json``)."""
        def comparison(c: Comparison) -> dict[str, Any]:
            return {'matched': c.matched, 'max_difference': c.max_difference,
                    'replayed_only': c.replayed_only, 'recorded_only': c.recorded_only}

        return {
            'bag': self.bag, 'duration': self.duration, 'elapsed': self.elapsed,
            'speed': self.speed,
            'tolerances': {'curvature': CURVATURE_TOLERANCE, 'command': COMMAND_TOLERANCE,
                           'stiffness': STIFFNESS_TOLERANCE, 'step_time': STEP_TIME_TOLERANCE},
            'estimators': [{'segment': e.segment, 'start_index': e.start_index,
                            'aligned': e.aligned, 'samples': e.samples,
                            'curvature': comparison(e.curvature), 'skipped': e.skipped}
                           for e in self.estimators],
            'controllers': [{'node': c.node, 'mode': c.mode, 'spans': c.spans,
                             'periods': c.periods, 'feedforward': comparison(c.feedforward),
                             'feedback': comparison(c.feedback), 'error': comparison(c.error)}
                            for c in self.controllers],
            'learners': [{'segment': learner.segment, 'steps': learner.steps,
                          'recorded_steps': learner.recorded_steps,
                          'step_time': comparison(learner.step_time),
                          'stiffness': learner.stiffness,
                          'recorded_stiffness': learner.recorded_stiffness,
                          'message': learner.message} for learner in self.learners],
            'notes': list(self.notes),
            'failures': self.failures(),
        }

    def describe(self) -> str:
        lines = [f'replay of {self.bag}: {self.duration:.1f} s of samples in {self.elapsed:.2f} s '
                 f'of CPU ({self.speed:.0f}x real time)']
        for e in self.estimators:
            c = e.curvature
            geometry = (f'r {e.geometry[0] * 1e3:.3f} mm, l {e.geometry[1] * 1e3:.2f} mm'
                        if e.geometry else 'no geometry')
            lines.append(f'  estimator {e.segment}: {e.samples} raw samples from #{e.start_index}'
                         f' ({"aligned" if e.aligned else "NOT aligned"}), {geometry}; curvature '
                         f'{c.matched} samples matched, max difference {c.max_difference:.3g} '
                         f'1/m (tolerance {CURVATURE_TOLERANCE:g}), {c.recorded_only} recorded '
                         f'samples not replayed; {e.skipped} raw samples the live estimator '
                         'never took (not replayed)')
        for ctl in self.controllers:
            lines.append(f'  controller {ctl.node} ({ctl.mode}): {ctl.periods} periods in '
                         f'{ctl.spans} enabled spans; feedforward max difference '
                         f'{ctl.feedforward.max_difference:.3g} Pa, feedback '
                         f'{ctl.feedback.max_difference:.3g} Pa (tolerance '
                         f'{COMMAND_TOLERANCE:g} Pa), {ctl.feedback.recorded_only} recorded '
                         'periods unmatched')
        for learner in self.learners:
            lines.append(f'  learner {learner.segment}: {learner.steps} steps '
                         f'({learner.recorded_steps} recorded), step starts within '
                         f'{learner.step_time.max_difference:.3f} s (tolerance '
                         f'{STEP_TIME_TOLERANCE:g} s); K_b {learner.stiffness * 1e3:.2f} kN mm^2, '
                         f'recorded {learner.recorded_stiffness * 1e3:.2f} (tolerance '
                         f'{STIFFNESS_TOLERANCE:.0%}): {learner.message}')
        lines += [f'  note: {n}' for n in self.notes]
        failures = self.failures()
        lines.append('  within the stated tolerances' if not failures else
                     '  OUTSIDE the stated tolerances:\n' + '\n'.join(f'    {f}' for f in
                                                                      failures))
        return '\n'.join(lines)


# --- parameters as the nodes declared them ----------------------------------------------------
def _number(params: dict[str, Any], name: str, default: float) -> float:
    value = params.get(name, default)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else default


def _node_name(session: Session, segment: SegmentStreams, name: str) -> str:
    return f'{segment.namespace}/{name}'


# --- estimator ---------------------------------------------------------------------------------
def _pipeline(session: Session, spec: SegmentSpec, params: dict[str, Any]
              ) -> tuple[SegmentEstimator, RestMeasurements]:
    pipeline = SegmentEstimator(
        spec.skin, spec.curvature_offset,
        alpha=_number(params, 'alpha', DEFAULT_ALPHA),
        offset_mode=str(params.get('offset_mode', 'per_axis')),
        stretch_threshold=_number(params, 'stretch_threshold', STRETCH_THRESHOLD),
        stale_timeout=_number(params, 'stale_timeout', DEFAULT_STALE_TIMEOUT),
    )
    measurements = RestMeasurements(
        spec.skin,
        _number(params, 'geometry_duration', DEFAULT_GEOMETRY_DURATION),
        min_samples=int(_number(params, 'min_geometry_samples', DEFAULT_MIN_GEOMETRY_SAMPLES)),
        rest_pressure=_number(params, 'rest_pressure', DEFAULT_REST_PRESSURE),
    )
    return pipeline, measurements


def _timed(session: Session, samples: Sequence[Sample]) -> list[tuple[int, Sample]]:
    """Return the samples that have a sample time, with it (ns)."""
    return [(t, sample) for t, sample in zip(session.times_of(samples), samples, strict=True)
            if t is not None]


def _same_lengths(estimate: Estimate, recorded: Sample) -> bool:
    return all(a == b or (math.isnan(a) and math.isnan(b))
               for a, b in zip(estimate.lengths, recorded.values, strict=True))


def _start_by_lengths(session: Session, spec: SegmentSpec, params: dict[str, Any],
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


def _start_by_geometry(session: Session, spec: SegmentSpec, params: dict[str, Any],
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
    duration = round(_number(params, 'geometry_duration', DEFAULT_GEOMETRY_DURATION) * NS_PER_S)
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


def _estimator_start(session: Session, spec: SegmentSpec, params: dict[str, Any],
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
    params = session.node_parameters(_node_name(session, segment, 'estimator'))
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


# --- controller --------------------------------------------------------------------------------
def _latest(samples: Sequence[Sample], keys: Sequence[int], publish_time: int) -> Sample | None:
    index = bisect_right(keys, publish_time) - 1
    return samples[index] if index >= 0 else None


def _spans(samples: Sequence[Sample], gap: int) -> list[list[Sample]]:
    """Split the outputs of a controller into the spans it was enabled (gaps longer than gap)."""
    spans: list[list[Sample]] = []
    for sample in samples:
        if spans and sample.stamp - spans[-1][-1].stamp <= gap:
            spans[-1].append(sample)
        else:
            spans.append([sample])
    return spans


def _held_reference(law: CurvatureController, references: Sequence[Sample],
                    keys: Sequence[int], handled: int,
                    used: tuple[float, ...] | None) -> Sample | None:
    """
    Return the reference the controller held when it ran: the newest it had taken.

    That is the last one published before it ran, unless it had not taken that one yet (its
    executor ran the curvature first): then an earlier one, the newest whose clamped value is the
    reference the node says it used.
    """
    index = bisect_right(keys, handled) - 1
    if index < 0:
        return None
    if used is None:
        return references[index]
    for candidate in range(index, max(-1, index - REFERENCE_LOOKBACK), -1):
        kx, ky = references[candidate].values
        reachable = law.reachable
        clamped = reachable.clamp(kx, ky)[:2] if reachable is not None else (kx, ky)
        if clamped == used:
            return references[candidate]
    return references[index]


def _take_model(law: CurvatureController, model: Sample | None, current: Sample | None,
                fixed: float | None, actuators: tuple[ForceSurface, ...]) -> Sample | None:
    """Give ``law`` the recorded ``model`` (K_b ``fixed`` if given) unless it has it already."""
    if model is None or model is current:
        return current
    radius, length, learned = model.values[0], model.values[1], model.values[2]
    law.model = ControlModel(radius, length, learned if fixed is None else fixed, actuators)
    return model


def replay_controller(session: Session, segment: SegmentStreams, node: str,
                      outputs: dict[str, list[Sample]],
                      curvature: list[tuple[Sample, tuple[float, float]]]) -> ControllerReplay:
    spec = session.experiment.segment(segment.name)
    params = session.node_parameters(node)
    if 'mode' not in params:
        raise SessionError(f'{session.bag.path}: no parameters of {node} in /parameter_events '
                           '(record from before the stack starts)')
    mode = str(params['mode'])
    rate = _number(params, 'rate', DEFAULT_RATE)
    stiffness_source = str(params.get('stiffness_source', 'learned'))
    fixed = _number(params, 'bending_stiffness', math.nan)
    stiffness = fixed if stiffness_source == 'fixed' else None
    errors = outputs.get('error', [])
    references = segment.reference
    reference_keys = [s.publish_time for s in references]
    models = segment.model
    model_keys = [s.publish_time for s in models]
    recorded_ff = {e.stamp: f.values for e, f in zip(errors, outputs.get('feedforward', []),
                                                      strict=False)}
    recorded_fb = {e.stamp: f.values for e, f in zip(errors, outputs.get('feedback', []),
                                                      strict=False)}
    recorded_error = {e.stamp: e.values for e in errors}
    feedforward, feedback, error = Comparison(), Comparison(), Comparison()
    # The first sample of each stamp (the last written wins, so they are written from the end).
    by_stamp = {curvature[index][0].stamp: index for index in range(len(curvature) - 1, -1, -1)}
    # When the node ran each recorded period: (its clock, the publish time of its outputs, the
    # reference it used after clamping).
    ran = {e.stamp: (r.stamp, r.publish_time, r.values)
           for e, r in zip(errors, outputs.get('reference', []), strict=False)}
    gap = round(max(3.0 / rate, 0.3) * NS_PER_S)
    spans = _spans(errors, gap)
    periods = 0
    replayed: set[int] = set()
    for span in spans:
        first = by_stamp.get(span[0].stamp)
        if first is None:
            continue
        last_stamp = span[-1].stamp
        law = CurvatureController(mode, session.experiment.max_pressure,
                                  _number(params, 'kp', DEFAULT_KP),
                                  _number(params, 'kd', DEFAULT_KD),
                                  period=1.0 / DEFAULT_RATE,
                                  hold=_number(params, 'feedback_hold', 0.0))
        schedule = PeriodSchedule(rate)
        model_used: Sample | None = None
        in_span = []
        for item in itertools.islice(curvature, first, None):
            if item[0].stamp > last_stamp:
                break
            in_span.append(item)
        # On a sample the node ran no period on, its clock was the last /clock published before
        # the sample or, when it had not taken that one yet (another topic, another queue), the
        # one before: the replay takes the earlier, so it runs a period the node did not only
        # where the node would have had to either way.
        clocks = session.times_of([sample for sample, _ in in_span], lag=1)
        taken: Sample | None = None  # the reference the last replayed period used
        for (sample, kappa), clock in zip(in_span, clocks, strict=True):
            period = ran.get(sample.stamp)
            if period is not None:
                now, handled, used = period
            else:
                if clock is None:
                    continue
                now, handled = clock, sample.publish_time
            index = bisect_right(reference_keys, handled)
            if index == 0:
                continue  # no reference yet: the node ran nothing (_held_reference)
            # The model matters only where a period runs (to its step and reference clamp): it
            # is looked up there, and before the reference where that is matched by its clamp.
            if period is not None:
                model_used = _take_model(law, _latest(models, model_keys, handled), model_used,
                                         stiffness, spec.skin.actuators)
                reference = _held_reference(law, references, reference_keys, handled, used)
            else:
                reference = references[index - 1]
                values = reference.values
                if taken is not None and schedule.steps((values[0], values[1])):
                    # A step would have run a period on this sample and the node ran none: it
                    # had not taken the step yet (its executor ran the curvature first).
                    reference = taken
            assert reference is not None
            kappa_ref = (reference.values[0], reference.values[1])
            dt = schedule.on_sample(now, kappa_ref)
            if dt is None:
                continue
            if period is None:
                model_used = _take_model(law, _latest(models, model_keys, handled), model_used,
                                         stiffness, spec.skin.actuators)
            taken = reference
            out = law.step(kappa_ref, kappa, dt)
            periods += 1
            replayed.add(sample.stamp)
            recorded = recorded_fb.get(sample.stamp)
            if recorded is None:
                feedback.replayed_only += 1
                continue
            feedback.add(max(abs(a - b) for a, b in zip(out.feedback, recorded, strict=True)))
            feedforward.add(max(abs(a - b) for a, b in
                                zip(out.feedforward, recorded_ff[sample.stamp], strict=True)))
            recorded_e = recorded_error[sample.stamp]
            error.add(max(abs(out.error[0] - recorded_e[0]), abs(out.error[1] - recorded_e[1])))
    missing = sum(1 for stamp in recorded_fb if stamp not in replayed)
    feedback.recorded_only = feedforward.recorded_only = error.recorded_only = missing
    return ControllerReplay(node, mode, len(spans), periods, feedforward, feedback, error)


# --- learner -----------------------------------------------------------------------------------
def _learner_spans(segment: SegmentStreams, learner: str) -> list[tuple[int, int]]:
    """(from, to) publish times over which ``learner`` held the segment (actuation/owner)."""
    spans = []
    held: int | None = None
    for publish_time, owner in segment.owner:
        if owner == learner and held is None:
            held = publish_time
        elif owner != learner and held is not None:
            spans.append((held, publish_time))
            held = None
    if held is not None:
        spans.append((held, 2**63 - 1))
    return spans


def _settings(params: dict[str, Any]) -> SequenceSettings:
    base = SettleCriteria()
    criteria = SettleCriteria(
        window=_number(params, 'settle_window', base.window),
        creep_time=_number(params, 'creep_time', base.creep_time),
        tolerance=_number(params, 'settle_tolerance', base.tolerance),
        floor=_number(params, 'settle_floor', base.floor),
        band=_number(params, 'settle_band', base.band),
        pressure_tolerance=_number(params, 'pressure_tolerance', base.pressure_tolerance),
        pressure_rate=_number(params, 'pressure_rate', base.pressure_rate),
    )
    return SequenceSettings(criteria, _number(params, 'vent_pressure', DEFAULT_VENT_PRESSURE),
                            _number(params, 'rest_timeout', DEFAULT_SETTLE_TIMEOUT),
                            _number(params, 'stale_timeout', DEFAULT_STALE_TIMEOUT))


def _events(session: Session, segment: SegmentStreams,
            curvature: list[tuple[Sample, tuple[float, float]]], start: int,
            end: int) -> list[tuple[int, int, str, Any]]:
    """
    Return the learner's inputs published in [start, end] ns, in publish order, with times.

    As the learner times them: a curvature by its stamp (its raw sample's time), a pressure by
    the last /clock published before it (skin_ros.sample_time). The two streams are merged as
    heapq.merge merges them, a curvature first on a tie.
    """
    curvatures = [(sample.stamp, sample.publish_time, 'curvature', kappa)
                  for sample, kappa in curvature if start <= sample.publish_time <= end]
    measured = segment.pressure  # in publish order
    first = bisect_left(measured, start, key=lambda s: s.publish_time)
    last = bisect_right(measured, end, key=lambda s: s.publish_time)
    span = [s for s in measured[first:last] if len(s.values) == 4]
    pressures = [(now, sample.publish_time, 'pressures', sample.values)
                 for now, sample in zip(session.times_of(span), span, strict=True)
                 if now is not None]
    merged = []
    i = j = 0
    while i < len(curvatures) and j < len(pressures):
        if pressures[j][1] < curvatures[i][1]:
            merged.append(pressures[j])
            j += 1
        else:
            merged.append(curvatures[i])
            i += 1
    return merged + curvatures[i:] + pressures[j:]


def _heard_before(session: Session, segment: SegmentStreams,
                  curvature: list[tuple[Sample, tuple[float, float]]], until: int) -> Readings:
    """
    Return what the learner had last heard of each stream by ``until`` ns (publish time).

    The last of each stream that ``_events`` gives up to then: Readings keeps only those.
    """
    readings = Readings()
    heard = [sample.stamp for sample, _ in curvature if sample.publish_time <= until]
    if heard:
        readings.note_curvature(heard[-1] * 1e-9)
    measured = segment.pressure  # in publish order
    for index in range(bisect_right(measured, until, key=lambda s: s.publish_time) - 1, -1, -1):
        sample = measured[index]
        now = session.time_of(sample.publish_time, sample.log_time)
        if len(sample.values) == 4 and now is not None:
            readings.note_pressures(now * 1e-9, sample.values)
            break
    return readings


def replay_learner(session: Session, segment: SegmentStreams,
                   curvature: list[tuple[Sample, tuple[float, float]]],
                   geometry: tuple[float, float] | None) -> list[LearnerReplay]:
    learner = _node_name(session, segment, 'learner')
    params = session.node_parameters(learner)
    spec = session.experiment.segment(segment.name)
    settings = _settings(params)
    timeout = _number(params, 'settle_timeout', DEFAULT_SETTLE_TIMEOUT)
    check_period = round(NS_PER_S / _number(params, 'check_rate', 10.0))
    results = []
    for begin, end in _learner_spans(segment, learner):
        commands = [c for c in segment.command if begin <= c.publish_time <= end]
        started = next((c for c in commands if any(v > 0.0 for v in c.values)), None)
        if started is None or geometry is None:
            continue
        start = session.time_of(started.publish_time, started.log_time)
        if start is None:
            continue
        steps = plan_steps([], [], session.experiment.max_pressure)
        readings = _heard_before(session, segment, curvature, started.publish_time)
        sequence = LearningSequence(steps, timeout, geometry[0], geometry[1], spec, settings,
                                    readings=readings)
        events = list(sequence.start(start * 1e-9))
        next_tick = start + check_period
        for now, _, kind, values in _events(session, segment, curvature,
                                            started.publish_time + 1, end):
            while next_tick <= now and not sequence.done:
                events += sequence.tick(next_tick * 1e-9, True)
                next_tick += check_period
            if sequence.done:
                break
            if kind == 'curvature':
                events += sequence.curvature(now * 1e-9, values[0], values[1])
            else:
                events += sequence.pressures(now * 1e-9, values)
        replayed_starts = [e.at for e in events if isinstance(e, StepStarted)]
        recorded_starts = []
        previous: tuple[float, ...] | None = None
        for command in commands:
            if command.values != previous and any(v > 0.0 for v in command.values):
                t = session.time_of(command.publish_time, command.log_time)
                if t is not None:
                    recorded_starts.append(t * 1e-9)
            previous = command.values
        step_time = Comparison()
        for a, b in zip(replayed_starts, recorded_starts, strict=False):
            step_time.add(abs(a - b))
        finished = sequence.finished
        stats = finished.result.statistics if isinstance(finished, Finished) else None
        learned = next((m.values[2] for m in segment.model
                        if m.publish_time >= begin and m.values[5] == 1.0), math.nan)
        results.append(LearnerReplay(
            segment.name, len(replayed_starts), len(recorded_starts), step_time,
            stats.mean if stats is not None else math.nan, learned,
            finished.message if finished is not None else 'the sequence did not finish'))
    return results


# --- the whole replay ----------------------------------------------------------------------------
def replay(session: Session, progress: Callable[[str], None] | None = None) -> ReplayResult:
    """Replay every segment's estimator, controllers and learner of ``session``."""
    started = time.process_time()
    estimators, controllers, learners = [], [], []
    notes = []
    if not session.sim_time:
        notes.append('no /clock in the bag: samples are timed by their receive time, so the '
                     "replay approximates the nodes' clocks")
    for segment in session.segments.values():
        if not segment.raw:
            continue
        if progress is not None:
            progress(segment.name)
        estimator = replay_estimator(session, segment)
        estimators.append(estimator)
        if not estimator.aligned and estimator.recorded_geometry is not None:
            notes.append(f'{segment.name}: the raw samples the recorded estimator began with are '
                         'not in the bag; its recorded geometry was set where it published it')
        for node, outputs in sorted(segment.controllers.items()):
            try:
                controllers.append(replay_controller(session, segment, node, outputs,
                                                     estimator.output))
            except SessionError as error:
                notes.append(str(error))
        geometry = estimator.geometry or estimator.recorded_geometry
        learners += replay_learner(session, segment, estimator.output, geometry)
    elapsed = time.process_time() - started
    # The session's sampled span (the first raw sample to the last), not the bag's duration: a
    # recorder started before the driver adds seconds in which there is nothing to replay.
    raws = [segment.raw for segment in session.segments.values() if segment.raw]
    duration = ((max(r[-1].publish_time for r in raws) - min(r[0].publish_time for r in raws))
                / NS_PER_S if raws else 0.0)
    return ReplayResult(str(session.bag.path), duration, elapsed, estimators, controllers,
                        learners, notes)
