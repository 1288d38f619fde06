"""The learner's replay: the learning sequence on the replayed curvature and recorded pressures."""

from __future__ import annotations

from bisect import bisect_left, bisect_right
import math
from typing import Any

from skin_bag.recording import Sample, SegmentStreams, Session
from skin_bag.replay.nodes import node_name, recorded_parameters
from skin_bag.replay.results import Comparison, LearnerReplay
from skin_model.learning import (
    Finished,
    LearningSequence,
    plan_steps,
    Readings,
    StepStarted,
)
from skin_model.scheduling import NS_PER_S
from skin_ros.declarations.learner_parameters import LearnerParameters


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
    learner = node_name(session, segment, 'learner')
    params = recorded_parameters(session, learner, LearnerParameters)
    spec = session.experiment.segment(segment.name)
    settings = params.settings
    timeout = params.settle_timeout
    check_period = round(NS_PER_S / params.check_rate)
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
