"""The learning sequence as a state machine: streams and ticks in, the command and events out."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
import enum
import math
from typing import Protocol

from skin_model.learning.plan import DEFAULT_SETTLE_TIMEOUT, Step
from skin_model.learning.samples import (
    LearningResult,
    step_sample,
    StepSample,
    summarize,
    unsettled_sample,
)
from skin_model.learning.settle import SettleCriteria, Settled, SettleDetector
from skin_model.pressures import Pressures, VENTED
from skin_model.skin import SegmentSpec
from skin_model.units import PSI
from skin_model.validation import positive

#: Default: the segment is vented when every measured pressure is below this (Pa).
DEFAULT_VENT_PRESSURE = 0.5 * PSI
#: Default: a stream not heard for this long (s) is stale and a running sequence aborts.
DEFAULT_STALE_TIMEOUT = 0.5


class Detector(Protocol):
    """What the sequence asks of a settle detector (``SettleDetector``, or one replacing it)."""

    def add_curvature(self, stamp: float, kappa_x: float, kappa_y: float) -> None: ...

    def add_pressures(self, stamp: float, pressures: Sequence[float]) -> None: ...

    def problem(self) -> str: ...

    def state(self) -> Settled | None: ...

    @property
    def settled(self) -> bool: ...


#: Builds the detector of one commanded state from (target in Pa, criteria, start time in s).
DetectorFactory = Callable[[Sequence[float], SettleCriteria, float], Detector]


@dataclass(frozen=True)
class SequenceSettings:
    """The settings a running sequence reads; the caller may replace them while it runs."""

    criteria: SettleCriteria = SettleCriteria()
    vent_pressure: float = DEFAULT_VENT_PRESSURE  # Pa
    rest_timeout: float = DEFAULT_SETTLE_TIMEOUT  # s, longest wait for rest between actuators
    stale_timeout: float = DEFAULT_STALE_TIMEOUT  # s

    def __post_init__(self) -> None:
        positive('vent_pressure', self.vent_pressure, 'Pa')
        positive('rest_timeout', self.rest_timeout, 's')
        positive('stale_timeout', self.stale_timeout, 's')

    @property
    def rest_criteria(self) -> SettleCriteria:
        """At rest: the settle criteria, with every pressure within ``vent_pressure`` of 0 Pa."""
        return replace(self.criteria, pressure_tolerance=self.vent_pressure)


@dataclass
class Readings:
    """When each stream was last heard (the caller's s) and the last measured pressures (Pa)."""

    pressure_at: float | None = None
    curvature_at: float | None = None
    pressures: Pressures = (math.nan, math.nan, math.nan, math.nan)

    def note_pressures(self, now: float, pressures: Sequence[float]) -> None:
        if len(pressures) != 4:
            raise ValueError(f'pressures must have 4 values in Pa, got {len(pressures)}')
        self.pressure_at = now
        self.pressures = (pressures[0], pressures[1], pressures[2], pressures[3])

    def note_curvature(self, now: float) -> None:
        self.curvature_at = now

    def pressure_age(self, now: float) -> float:
        """Seconds since the last measured pressures (inf when never heard)."""
        return math.inf if self.pressure_at is None else now - self.pressure_at

    def curvature_age(self, now: float) -> float:
        """Seconds since the last curvature (inf when never heard)."""
        return math.inf if self.curvature_at is None else now - self.curvature_at


class Outcome(enum.Enum):
    SUCCEEDED = 'succeeded'
    ABORTED = 'aborted'
    CANCELED = 'canceled'


@dataclass(frozen=True)
class StepStarted:
    """A step's command is held from ``at`` (s) on."""

    at: float
    step: Step
    total: int


@dataclass(frozen=True)
class StepFinished:
    """A step settled or timed out; ``sample`` says what it measured (feedback)."""

    at: float
    sample: StepSample
    total: int


@dataclass(frozen=True)
class Resting:
    """Between actuators: the segment is vented and waited on until it is at rest."""

    at: float
    after: int  # the actuator just driven
    before: int  # the actuator driven next


@dataclass(frozen=True)
class RestIncomplete:
    """The rest timed out with every pressure vented: the sequence goes on, with this warning."""

    at: float
    message: str


@dataclass(frozen=True)
class Finished:
    """The sequence ended: ``result`` holds its message and, on success, the learned K_b."""

    at: float
    outcome: Outcome
    result: LearningResult
    samples: tuple[StepSample, ...]

    @property
    def message(self) -> str:
        return self.result.message


Event = StepStarted | StepFinished | Resting | RestIncomplete | Finished


class _Phase(enum.Enum):
    READY = 'ready'  # not started
    STEP = 'step'  # holding a step's command until it settles or times out
    REST = 'rest'  # vented between actuators, until at rest or the rest timeout
    DONE = 'done'


class LearningSequence:
    """
    The stiffness learning sequence of 2019 §V-B as a state machine.

    Inputs, each with the caller's time stamp in s: ``start``, every ``curvature`` and
    ``pressures`` sample, a periodic ``tick``, ``cancel`` and ``abort``. Each returns the events it
    caused; ``command`` is what to hold on the actuators now (VENTED between actuators, when done
    and before the start). Each step holds its command until the detector says it settled (checked
    on every curvature sample) or the settle timeout passes (checked on ticks: an unsettled
    sample); between two actuators the segment is vented until at rest (``rest_criteria``) or
    ``rest_timeout``, which aborts when a pressure is still above ``vent_pressure`` and otherwise
    goes on with a RestIncomplete warning. A tick aborts when pressures are stale, or when
    curvature is stale and no estimator publishes it. Cancel and abort end at once, vented,
    keeping the samples taken for the result. Inputs after the end change nothing.
    """

    def __init__(
        self,
        steps: Sequence[Step],
        settle_timeout: float,
        radius: float,
        length: float,
        segment: SegmentSpec,
        settings: SequenceSettings | None = None,
        *,
        readings: Readings | None = None,
        detector: DetectorFactory = SettleDetector,
        curvature_topic: str = 'curvature',
    ) -> None:
        if not steps:
            raise ValueError('steps: a learning sequence needs at least one step')
        self.steps = tuple(steps)
        self.settle_timeout = positive('settle_timeout', settle_timeout, 's')
        self.radius = positive('radius', radius, 'm')
        self.length = positive('length', length, 'm')
        self.segment = segment
        #: Read at each step (criteria), each rest (rest criteria and timeout) and each tick.
        self.settings = settings if settings is not None else SequenceSettings()
        #: The streams as last heard; those from before the start count (readings given).
        self.readings = replace(readings) if readings is not None else Readings()
        self.curvature_topic = curvature_topic
        self._new_detector = detector
        self._phase = _Phase.READY
        self._index = 0  # the step held, or while resting the step that follows the rest
        self._detector: Detector | None = None
        self._deadline = math.inf
        self._samples: list[StepSample] = []
        self.finished: Finished | None = None

    # --- outputs -------------------------------------------------------------------------
    @property
    def command(self) -> Pressures:
        """The pressures (Pa) to hold on the four actuators now."""
        if self._phase is _Phase.STEP:
            return self.steps[self._index].command
        return VENTED

    @property
    def step(self) -> Step | None:
        """The step whose command is held now (None while resting, before the start or done)."""
        return self.steps[self._index] if self._phase is _Phase.STEP else None

    @property
    def resting(self) -> bool:
        return self._phase is _Phase.REST

    @property
    def done(self) -> bool:
        return self._phase is _Phase.DONE

    @property
    def samples(self) -> tuple[StepSample, ...]:
        return tuple(self._samples)

    # --- inputs --------------------------------------------------------------------------
    def start(self, now: float) -> list[Event]:
        """Hold the first step's command from ``now`` s on."""
        if self._phase is not _Phase.READY:
            raise RuntimeError('the learning sequence has started already')
        return self._begin_step(now)

    def curvature(self, now: float, kappa_x: float, kappa_y: float) -> list[Event]:
        """Take a curvature sample (1/m); one that is not finite is no reading, and ignored."""
        if not (math.isfinite(kappa_x) and math.isfinite(kappa_y)):
            return []
        self.readings.note_curvature(now)
        detector = self._detector
        if detector is None:
            return []
        detector.add_curvature(now, kappa_x, kappa_y)
        return self._settled(now) if detector.settled else []

    def pressures(self, now: float, pressures: Sequence[float]) -> list[Event]:
        """Take four measured pressures (Pa, NaN: a failed sensor); settling waits on curvature."""
        self.readings.note_pressures(now, pressures)
        if self._detector is not None:
            self._detector.add_pressures(now, pressures)
        return []

    def tick(self, now: float, estimator_publishing: bool) -> list[Event]:
        """
        Check periodically: stale readings abort, a passed deadline ends the step or the rest.

        ``estimator_publishing``: whether any node publishes the curvature stream now (a fact of
        the graph only the caller knows); without one, curvature that has gone stale aborts.
        """
        detector = self._detector
        if detector is None:
            return []
        stale = self.settings.stale_timeout
        pressure_age = self.readings.pressure_age(now)
        if pressure_age > stale:
            age = 'never' if self.readings.pressure_at is None else f'{pressure_age:.2f} s'
            return self.abort(now, f'stale readings: no pressure/measured for {age} '
                                   f'(stale_timeout {stale:g} s); is the driver running?')
        curvature_age = self.readings.curvature_age(now)
        if curvature_age > stale and not estimator_publishing:
            return self.abort(now, f'no curvature for {curvature_age:.2f} s and no estimator '
                                   f'publishes {self.curvature_topic}')
        if now < self._deadline:
            return []
        why = detector.problem()
        if curvature_age > stale:
            why = (f'no curvature for {curvature_age:.2f} s: the estimator withholds it '
                   '(see /diagnostics)')
        return self._timed_out(now, why)

    def cancel(self, now: float) -> list[Event]:
        """End now, vented; the model stays as it was."""
        if self._phase is _Phase.DONE:
            return []
        done, total = len(self._samples), len(self.steps)
        return self._stop(now, Outcome.CANCELED,
                          f'canceled after {done} of {total} steps; vented, model unchanged')

    def abort(self, now: float, reason: str) -> list[Event]:
        """End now, vented, for ``reason``; the model stays as it was."""
        if self._phase is _Phase.DONE:
            return []
        done, total = len(self._samples), len(self.steps)
        return self._stop(now, Outcome.ABORTED, f'aborted after {done} of {total} steps: '
                                                f'{reason}; vented, model unchanged')

    # --- transitions ---------------------------------------------------------------------
    def _hold(self, now: float, target: Pressures, criteria: SettleCriteria,
              timeout: float) -> None:
        self._detector = self._new_detector(target, criteria, now)
        self._deadline = now + timeout

    def _begin_step(self, now: float) -> list[Event]:
        step = self.steps[self._index]
        self._phase = _Phase.STEP
        self._hold(now, step.command, self.settings.criteria, self.settle_timeout)
        return [StepStarted(now, step, len(self.steps))]

    def _settled(self, now: float) -> list[Event]:
        if self._phase is _Phase.REST:
            return self._begin_step(now)
        assert self._detector is not None
        step = self.steps[self._index]
        state = self._detector.state()
        if state is None:  # a detector that calls a state without curvature settled
            return self._step_done(now, unsettled_sample(step, None, self.settle_timeout, ''))
        surface = self.segment.skin.actuators[step.actuator - 1]
        return self._step_done(now, step_sample(step, state, self.radius, self.length, surface))

    def _timed_out(self, now: float, why: str) -> list[Event]:
        if self._phase is _Phase.REST:
            vent = self.settings.vent_pressure
            if any(not p <= vent for p in self.readings.pressures):
                return self.abort(now, f'the segment did not vent: {why}')
            # Still creeping back: the next actuator's equilibrium does not depend on it.
            warning = RestIncomplete(now, f'not fully at rest between actuators: {why}')
            return [warning, *self._begin_step(now)]
        assert self._detector is not None
        step = self.steps[self._index]
        state = self._detector.state()
        return self._step_done(now, unsettled_sample(step, state, self.settle_timeout, why))

    def _step_done(self, now: float, sample: StepSample) -> list[Event]:
        self._samples.append(sample)
        events: list[Event] = [StepFinished(now, sample, len(self.steps))]
        self._index += 1
        if self._index == len(self.steps):
            return [*events, *self._complete(now)]
        previous, following = self.steps[self._index - 1], self.steps[self._index]
        if following.actuator == previous.actuator:
            return [*events, *self._begin_step(now)]
        self._phase = _Phase.REST
        self._hold(now, VENTED, self.settings.rest_criteria, self.settings.rest_timeout)
        return [*events, Resting(now, previous.actuator, following.actuator)]

    def _complete(self, now: float) -> list[Event]:
        result = summarize(self._samples, self.segment.material, self.radius)
        outcome = Outcome.SUCCEEDED if result.success else Outcome.ABORTED
        return self._finish(now, outcome, result)

    def _stop(self, now: float, outcome: Outcome, message: str) -> list[Event]:
        partial = summarize(self._samples, self.segment.material, self.radius)
        return self._finish(now, outcome, replace(partial, success=False, message=message))

    def _finish(self, now: float, outcome: Outcome, result: LearningResult) -> list[Event]:
        self._phase = _Phase.DONE
        self._detector = None
        self._deadline = math.inf
        self.finished = Finished(now, outcome, result, tuple(self._samples))
        return [self.finished]
