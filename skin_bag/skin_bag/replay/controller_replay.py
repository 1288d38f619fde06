"""A controller's replay: its periods on the replayed curvature and the recorded references."""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
import itertools

from skin_bag.recording import Sample, SegmentStreams, Session, SessionError
from skin_bag.replay.nodes import recorded_parameters
from skin_bag.replay.results import Comparison, ControllerReplay
from skin_model.actuator import ForceSurface
from skin_model.control import ControlModel, CurvatureController, DEFAULT_RATE
from skin_model.scheduling import NS_PER_S, PeriodSchedule
from skin_ros.declarations.controller_parameters import ControllerParameters
from skin_ros.names import (
    CONTROLLER_ERROR,
    CONTROLLER_FEEDBACK,
    CONTROLLER_FEEDFORWARD,
    CONTROLLER_REFERENCE,
)

#: How many references back a controller's held reference is looked for.
REFERENCE_LOOKBACK = 20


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
    if 'mode' not in session.node_parameters(node):
        raise SessionError(f'{session.bag.path}: no parameters of {node} in /parameter_events '
                           '(record from before the stack starts)')
    params = recorded_parameters(session, node, ControllerParameters)
    mode = params.mode
    rate = params.rate
    stiffness = params.bending_stiffness if params.stiffness_source == 'fixed' else None
    errors = outputs.get(CONTROLLER_ERROR, [])
    references = segment.reference
    reference_keys = [s.publish_time for s in references]
    models = segment.model
    model_keys = [s.publish_time for s in models]
    recorded_ff = {e.stamp: f.values for e, f in zip(
        errors, outputs.get(CONTROLLER_FEEDFORWARD, []), strict=False)}
    recorded_fb = {e.stamp: f.values for e, f in zip(
        errors, outputs.get(CONTROLLER_FEEDBACK, []), strict=False)}
    recorded_error = {e.stamp: e.values for e in errors}
    feedforward, feedback, error = Comparison(), Comparison(), Comparison()
    commands: list[tuple[int, tuple[float, ...], tuple[float, ...]]] = []
    # The first sample of each stamp (the last written wins, so they are written from the end).
    by_stamp = {curvature[index][0].stamp: index for index in range(len(curvature) - 1, -1, -1)}
    # When the node ran each recorded period: (its clock, the publish time of its outputs, the
    # reference it used after clamping).
    ran = {e.stamp: (r.stamp, r.publish_time, r.values)
           for e, r in zip(errors, outputs.get(CONTROLLER_REFERENCE, []), strict=False)}
    gap = round(max(3.0 / rate, 0.3) * NS_PER_S)
    spans = _spans(errors, gap)
    periods = 0
    replayed: set[int] = set()
    for span in spans:
        first = by_stamp.get(span[0].stamp)
        if first is None:
            continue
        last_stamp = span[-1].stamp
        law = CurvatureController(mode, session.experiment.max_pressure, params.kp, params.kd,
                                  period=1.0 / DEFAULT_RATE, hold=params.feedback_hold)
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
            commands.append((sample.stamp, tuple(out.feedforward), tuple(out.feedback)))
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
    return ControllerReplay(node, mode, len(spans), periods, feedforward, feedback, error,
                            commands)
