"""The learning sequence as a state machine, driven by synthetic streams (2019 §V-B)."""

import dataclasses
import functools
import math

import pytest
from scipy import optimize

from skin_model import defaults
from skin_model.learning import (
    bend_direction,
    Finished,
    LearningSequence,
    Outcome,
    plan_steps,
    Readings,
    RestIncomplete,
    Resting,
    SequenceSettings,
    SettleCriteria,
    Settled,
    StepFinished,
    StepStarted,
)
from skin_model.pressures import VENTED
from skin_model.stiffness import second_moment_solid
from skin_model.units import PSI

SEGMENT = defaults.default_segment()
R = SEGMENT.radius
L = SEGMENT.length
TRUE_KB = 0.080  # N m^2
MAX_P = defaults.MAX_PRESSURE
RATE = 100  # Hz, curvature and pressure samples
TICKS = 10  # samples per tick: 10 Hz, the learner's default check rate


@functools.cache
def equilibrium(actuator, pressure, stiffness=TRUE_KB):
    """Curvature where r F(p, l_a(kappa)) = K_b kappa (2019 Eqs 2, 3, 6)."""
    surface = SEGMENT.skin.actuators[actuator - 1]

    def balance(kappa):
        return R * surface.force(pressure, L * (1.0 - kappa * R)) - stiffness * kappa

    if balance(1e-9) <= 0.0:
        return 0.0
    return optimize.brentq(balance, 1e-9, 20.0, xtol=1e-12)


class Plant:
    """
    A segment that creeps: each regulator fills first-order (0.2 of the error per 10 ms sample)
    and the bend approaches the 2019 Eq 2 equilibrium of the measured pressures at once up to a
    standard-linear-solid creep, the simulator's Dragon Skin one (``creep_ratio`` 4 % over
    ``creep_time`` 2 s: the bend starts 3.8 % short and creeps there over about 2.1 s).

    ``floor``: pressure (Pa) an actuator's valve never vents below; ``drift``: 1/m per s a
    vented segment keeps drifting by; ``flip``: the curvature comes out rotated by 180 degrees
    (actuator or sensor numbering wrong).
    """

    def __init__(self, floor=0.0, drift=0.0, flip=False, creep_ratio=0.04, creep_time=2.0):
        self.measured = [0.0] * 4
        self.floor = floor
        self.drift_rate = drift
        self.flip = flip
        self.drift = 0.0
        self.creep_ratio = creep_ratio
        self.creep_time = creep_time
        self.creep = [0.0, 0.0]  # the creep dashpot's curvature, 1/m per axis
        self.bend = (0.0, 0.0)

    def advance(self, command):
        self.measured = [m + (c - m) * 0.2 for m, c in zip(self.measured, command, strict=True)]
        if self.floor:
            self.measured[0] = max(self.measured[0], self.floor)
        self.drift = self.drift + self.drift_rate / RATE if max(command) == 0.0 else 0.0
        equilibrium_bend = self.equilibrium()
        # Quasi-static standard linear solid: (1 + c) kappa - c z = kappa_eq, z' = (kappa - z) / T.
        c = self.creep_ratio
        self.bend = tuple((k + c * z) / (1.0 + c)
                          for k, z in zip(equilibrium_bend, self.creep, strict=True))
        self.creep = [z + (k - z) / (self.creep_time * RATE)
                      for k, z in zip(self.bend, self.creep, strict=True)]

    def equilibrium(self):
        kx = ky = 0.0
        for index, p in enumerate(self.measured):
            if p > 100.0:
                kappa = equilibrium(index + 1, round(p, 1))
                x, y = bend_direction(index + 1)
                kx += kappa * x
                ky += kappa * y
        return kx, ky

    def kappa(self):
        sign = -1.0 if self.flip else 1.0
        return sign * self.bend[0] + self.drift, sign * self.bend[1]


class Run:
    """What one drive of a sequence produced: events and the command after every sample."""

    def __init__(self):
        self.events = []
        self.commands = []  # (t, command)

    def of(self, kind):
        return [e for e in self.events if isinstance(e, kind)]

    @property
    def finished(self):
        (finished,) = self.of(Finished)
        return finished


def drive(sequence, plant, *, seconds=60.0, pressures=None, curvature=None, estimator=True,
          hook=None):
    """
    Start ``sequence`` at t = 0 and feed it the plant's streams at 100 Hz and ticks at 10 Hz.

    ``pressures``/``curvature``: t -> whether that stream is sent at t (default always);
    ``hook(sequence, t, run)`` runs after every sample and returns further events (cancel, abort).
    """
    run = Run()
    run.events += sequence.start(0.0)
    for k in range(1, int(seconds * RATE) + 1):
        t = k / RATE
        plant.advance(sequence.command)
        if pressures is None or pressures(t):
            run.events += sequence.pressures(t, plant.measured)
        if curvature is None or curvature(t):
            run.events += sequence.curvature(t, *plant.kappa())
        if k % TICKS == 0:
            run.events += sequence.tick(t, estimator)
        if hook is not None:
            run.events += hook(sequence, t, run)
        run.commands.append((t, sequence.command))
        if sequence.done:
            break
    return run


def assert_at_the_tick_after(deadline, at):
    """Deadlines and staleness are checked on ticks: ``at`` is the first tick from ``deadline``."""
    assert deadline - 1e-9 <= at < deadline + TICKS / RATE
    assert round(at * RATE) % TICKS == 0


def sequence(actuators=(), pressures=(), timeout=3.0, settings=None, **kwargs):
    steps = plan_steps(list(actuators), list(pressures), MAX_P)
    return LearningSequence(steps, timeout, R, L, SEGMENT, settings, **kwargs)


# --- whole sequences on the plant -----------------------------------------------------------


def test_default_sequence_learns_the_stiffness():
    seq = sequence()
    run = drive(seq, Plant())
    finished = run.finished
    assert finished.outcome is Outcome.SUCCEEDED, finished.message
    result = finished.result
    assert result.success
    assert result.statistics.mean == pytest.approx(TRUE_KB, rel=0.01)
    assert result.statistics.count == 12 and len(result.samples) == 12
    assert result.elastic_modulus == pytest.approx(
        result.statistics.mean / second_moment_solid(R), rel=1e-9)
    assert finished.message.startswith('K_b = ') and 'from 12 of 12 steps' in finished.message
    # Every step started and finished in order, and each actuator change began with a rest.
    kinds = [type(e).__name__ for e in run.events]
    one_actuator = ['StepStarted', 'StepFinished'] * 3
    assert kinds == [*one_actuator, 'Resting', *one_actuator, 'Resting', *one_actuator,
                     'Resting', *one_actuator, 'Finished']
    assert [e.step.index for e in run.of(StepStarted)] == list(range(1, 13))
    assert [(e.after, e.before) for e in run.of(Resting)] == [(1, 2), (2, 3), (3, 4)]
    feedback = run.of(StepFinished)
    assert all(f.sample.accepted and f.total == 12 for f in feedback)
    assert [f.sample.step.index for f in feedback] == list(range(1, 13))
    assert finished.samples == tuple(f.sample for f in feedback)
    assert seq.done and seq.command == VENTED and seq.samples == finished.samples


def test_a_creeping_bend_is_taken_at_its_final_value_not_on_its_way():
    # Each step is accepted once the fast response is over and the creep still to come is within
    # the tolerance; the creep extrapolation then gives the final bend, where a quiet spell took
    # the bend 3-4 % short of it.
    run = drive(sequence(), Plant())
    for finished in run.of(StepFinished):
        sample = finished.sample
        final = equilibrium(sample.step.actuator, round(sample.pressure, 1))
        assert sample.accepted
        assert sample.curvature == pytest.approx(final, rel=0.01), sample
    # And with the creep it assumes (2 s) off by a factor 1.5, the tolerance still bounds it.
    run = drive(sequence(), Plant(creep_time=3.0))
    assert run.finished.result.statistics.mean == pytest.approx(TRUE_KB, rel=0.015)


def test_without_creep_the_extrapolation_overshoots_by_at_most_the_tolerance():
    # The extrapolation takes the motion still left for creep: on a segment that does not creep,
    # the tail of the regulator's fill is extrapolated as if it were, by about the tolerance
    # (3 % of the final value, measured from the window's last sample) and never more.
    run = drive(sequence(), Plant(creep_ratio=0.0))
    for finished in run.of(StepFinished):
        sample = finished.sample
        final = equilibrium(sample.step.actuator, round(sample.pressure, 1))
        assert final <= sample.curvature <= final * 1.035, sample


def test_the_command_holds_each_step_alone_and_vents_between_actuators_and_at_the_end():
    seq = sequence(actuators=[2, 3], pressures=[15.0 * PSI, 22.0 * PSI])
    run = drive(seq, Plant())
    assert run.finished.outcome is Outcome.SUCCEEDED
    starts = {e.step.index: e.at for e in run.of(StepStarted)}
    ends = {e.sample.step.index: e.at for e in run.of(StepFinished)}
    steps = plan_steps([2, 3], [15.0 * PSI, 22.0 * PSI], MAX_P)
    for step in steps:
        held = [c for t, c in run.commands if starts[step.index] <= t < ends[step.index]]
        assert held and all(c == step.command for c in held)
    (rest,) = run.of(Resting)
    resting = [c for t, c in run.commands if ends[2] <= t < starts[3]]
    assert rest.at == ends[2] and resting and all(c == VENTED for c in resting)
    assert run.commands[-1][1] == VENTED
    # The next actuator starts only once every pressure is back below vent_pressure.
    assert starts[3] > ends[2]


def test_a_step_too_weak_to_bend_is_excluded_not_averaged():
    # 0.5 psi bends the segment less than MIN_CURVATURE: a note, no K_b, the others averaged.
    seq = sequence(actuators=[1], pressures=[0.5 * PSI, 18.5 * PSI, 22.0 * PSI])
    run = drive(seq, Plant())
    first = run.of(StepFinished)[0].sample
    assert not first.accepted and math.isnan(first.stiffness)
    assert 'too small to divide by' in first.note
    finished = run.finished
    assert finished.outcome is Outcome.SUCCEEDED
    assert 'from 2 of 3 steps (1 excluded)' in finished.message
    assert finished.result.statistics.mean == pytest.approx(TRUE_KB, rel=0.01)


def test_every_sample_excluded_aborts_with_the_summary():
    # Curvature the wrong way round: wrong numbering, every step excluded, nothing learned.
    seq = sequence(actuators=[1, 2], pressures=[20.0 * PSI])
    run = drive(seq, Plant(flip=True))
    notes = [f.sample.note for f in run.of(StepFinished)]
    assert len(notes) == 2 and all('check actuator and sensor numbering' in n for n in notes)
    finished = run.finished
    assert finished.outcome is Outcome.ABORTED
    assert finished.message == 'no valid sample in 2 steps: every step was excluded'
    assert not finished.result.success and finished.result.statistics is None
    assert seq.command == VENTED


def test_a_step_that_never_settles_times_out_into_an_unsettled_sample():
    # The regulator never reaches 22 psi (a supply limit): the step is not settled at 1.5 s.
    seq = sequence(actuators=[1], pressures=[22.0 * PSI, 15.0 * PSI], timeout=1.5)

    class Starved(Plant):
        def advance(self, command):
            super().advance([min(c, 18.0 * PSI) for c in command])

    run = drive(seq, Starved())
    first, second = (f.sample for f in run.of(StepFinished))
    assert not first.accepted
    assert first.note.startswith('did not settle within 1.5 s: actuator 1 measured')
    assert 'not within 2.00 psi of 22.00 psi' in first.note
    # The window means are still reported, and the deadline is checked on the 10 Hz ticks.
    assert first.kappa_y < 0.0 and first.pressure == pytest.approx(18.0 * PSI, rel=1e-3)
    assert_at_the_tick_after(run.of(StepStarted)[0].at + 1.5, run.of(StepFinished)[0].at)
    assert second.accepted
    assert run.finished.outcome is Outcome.SUCCEEDED
    assert '(1 excluded)' in run.finished.message


def test_stale_pressures_abort_and_vent_keeping_the_samples_taken():
    settings = SequenceSettings(stale_timeout=0.2)
    seq = sequence(settings=settings)
    stop = []

    def pressures(t):
        return not stop or t < stop[0]

    def hook(sequence, t, run):
        if not stop and len(run.of(StepFinished)) == 2:
            stop.append(t)  # the driver goes away
        return []

    run = drive(seq, Plant(), pressures=pressures, hook=hook)
    finished = run.finished
    assert finished.outcome is Outcome.ABORTED
    assert finished.message.startswith(
        'aborted after 2 of 12 steps: stale readings: no pressure/measured for 0.')
    assert finished.message.endswith(
        's (stale_timeout 0.2 s); is the driver running?; vented, model unchanged')
    assert_at_the_tick_after(stop[0] + 0.2, finished.at)
    assert not finished.result.success
    # The partial result keeps what was measured; the command is vented.
    assert finished.result.statistics.count == 2 and len(finished.samples) == 2
    assert seq.command == VENTED


def test_pressures_never_heard_abort_at_the_first_tick():
    seq = sequence()
    run = drive(seq, Plant(), pressures=lambda t: False)
    assert run.finished.at == pytest.approx(TICKS / RATE)
    assert ('aborted after 0 of 12 steps: stale readings: no pressure/measured for never '
            '(stale_timeout 0.5 s)') in run.finished.message


def test_readings_heard_before_the_start_count():
    # The learner accepts a goal only with fresh readings: those from before the start count.
    fresh = Readings()
    fresh.note_pressures(-0.05, VENTED)
    fresh.note_curvature(-0.05)
    seq = sequence(readings=fresh)
    assert seq.readings == fresh and seq.readings is not fresh
    assert seq.start(0.0) and seq.tick(0.1, True) == []
    late = sequence(readings=fresh)
    late.start(0.0)
    (finished,) = late.tick(0.6, True)
    assert 'no pressure/measured for 0.65 s' in finished.message


def test_no_curvature_and_no_estimator_aborts():
    seq = sequence()
    run = drive(seq, Plant(), curvature=lambda t: t < 0.25, estimator=False)
    finished = run.finished
    assert finished.outcome is Outcome.ABORTED
    assert finished.message.startswith('aborted after 0 of 12 steps: no curvature for 0.5')
    assert 's and no estimator publishes curvature; vented, model unchanged' in finished.message
    assert seq.command == VENTED


def test_the_curvature_topic_is_named_as_the_caller_resolves_it():
    # skin_model knows no graph names: whatever name the caller resolved is quoted as given.
    resolved = '<the name the learner resolved>'
    seq = sequence(curvature_topic=resolved)
    seq.start(0.0)
    seq.pressures(0.4, VENTED)
    (finished,) = seq.tick(0.5, False)
    assert f'no estimator publishes {resolved}' in finished.message


def test_curvature_withheld_by_a_running_estimator_times_the_step_out():
    # The estimator is there but publishes nothing (e.g. it cannot tell an axis): no abort; at
    # the deadline the step says why.
    seq = sequence(actuators=[1], pressures=[20.0 * PSI], timeout=1.0)
    run = drive(seq, Plant(), curvature=lambda t: t < 0.05, estimator=True)
    (feedback,) = run.of(StepFinished)
    assert feedback.at == pytest.approx(1.0)
    assert feedback.sample.note.startswith('did not settle within 1 s: no curvature for 0.9')
    assert feedback.sample.note.endswith('s: the estimator withholds it (see /diagnostics)')
    assert run.finished.outcome is Outcome.ABORTED
    assert 'every step was excluded' in run.finished.message


def test_a_segment_that_does_not_vent_aborts_at_the_rest_timeout():
    settings = SequenceSettings(rest_timeout=1.0)
    seq = sequence(actuators=[1, 2], pressures=[20.0 * PSI], settings=settings)
    run = drive(seq, Plant(floor=2.0 * PSI))
    (rest,) = run.of(Resting)
    finished = run.finished
    assert finished.outcome is Outcome.ABORTED
    assert_at_the_tick_after(rest.at + 1.0, finished.at)
    assert finished.message.startswith('aborted after 1 of 2 steps: the segment did not vent: '
                                       'actuator 1 measured 2.00 psi, not within 0.50 psi of '
                                       '0.00 psi')
    assert finished.result.statistics.count == 1
    assert not run.of(RestIncomplete)


def test_a_vented_segment_still_creeping_at_the_rest_timeout_goes_on_with_a_warning():
    settings = SequenceSettings(rest_timeout=1.0)
    seq = sequence(actuators=[1, 2], pressures=[20.0 * PSI], settings=settings)
    run = drive(seq, Plant(drift=1.0))
    (rest,) = run.of(Resting)
    (warning,) = run.of(RestIncomplete)
    assert_at_the_tick_after(rest.at + 1.0, warning.at)
    assert warning.message.startswith('not fully at rest between actuators: curvature still '
                                      'converging: ')
    second = run.of(StepStarted)[1]
    assert second.at == warning.at and second.step.actuator == 2
    assert run.finished.outcome is Outcome.SUCCEEDED


def test_cancel_mid_step_vents_at_once():
    seq = sequence()

    def hook(sequence, t, run):
        if len(run.of(StepFinished)) == 1 and t >= run.of(StepStarted)[1].at + 0.1:
            assert sequence.command != VENTED
            return sequence.cancel(t)
        return []

    run = drive(seq, Plant(), hook=hook)
    finished = run.finished
    assert finished.outcome is Outcome.CANCELED
    assert finished.message == 'canceled after 1 of 12 steps; vented, model unchanged'
    assert not finished.result.success and finished.result.statistics.count == 1
    assert run.commands[-1] == (finished.at, VENTED)
    # Nothing moves it after the end, and a second cancel or an abort changes nothing.
    assert seq.cancel(99.0) == [] and seq.abort(99.0, 'late') == []
    assert seq.tick(99.0, False) == [] and seq.curvature(99.0, 1.0, 0.0) == []
    assert seq.pressures(99.0, VENTED) == [] and seq.command == VENTED
    assert seq.finished is finished


def test_cancel_while_resting_between_actuators():
    seq = sequence()

    def hook(sequence, t, run):
        return sequence.cancel(t) if sequence.resting else []

    run = drive(seq, Plant(), hook=hook)
    assert run.finished.outcome is Outcome.CANCELED
    assert run.finished.message == 'canceled after 3 of 12 steps; vented, model unchanged'
    assert [type(e) for e in run.events[-2:]] == [Resting, Finished]


def test_abort_names_the_reason_and_keeps_the_samples():
    seq = sequence()

    def hook(sequence, t, run):
        if len(run.of(StepFinished)) == 4:
            return sequence.abort(t, 'the driver took back the actuators of skin/seg0')
        return []

    run = drive(seq, Plant(), hook=hook)
    finished = run.finished
    assert finished.outcome is Outcome.ABORTED
    assert finished.message == ('aborted after 4 of 12 steps: the driver took back the actuators '
                                'of skin/seg0; vented, model unchanged')
    assert finished.result.statistics.count == 4
    assert finished.result.statistics.mean == pytest.approx(TRUE_KB, rel=0.01)


def test_a_cancel_before_the_start_ends_it_without_a_command():
    seq = sequence()
    assert seq.command == VENTED and seq.step is None
    (finished,) = seq.cancel(0.0)
    assert finished.message == 'canceled after 0 of 12 steps; vented, model unchanged'
    assert finished.result.statistics is None and seq.command == VENTED


def test_the_sequence_is_deterministic():
    first = drive(sequence(), Plant()).events
    second = drive(sequence(), Plant()).events
    assert first == second


# --- transitions with a scripted detector ---------------------------------------------------


class Scripted:
    """A detector that settles when the test says so; it remembers what it was built with."""

    def __init__(self, target, criteria, started_at):
        self.target = tuple(target)
        self.criteria = criteria
        self.started_at = started_at
        self.ready = False
        self.curvature = []
        self.pressures = []

    def add_curvature(self, stamp, kappa_x, kappa_y):
        self.curvature.append((stamp, kappa_x, kappa_y))

    def add_pressures(self, stamp, pressures):
        self.pressures.append((stamp, tuple(pressures)))

    def problem(self):
        return '' if self.ready else 'scripted: not yet'

    def state(self):
        if not self.curvature:
            return None
        _, kx, ky = self.curvature[-1]
        return Settled(kx, ky, self.target)

    @property
    def settled(self):
        return self.ready


def scripted(**kwargs):
    built = []

    def factory(target, criteria, started_at):
        built.append(Scripted(target, criteria, started_at))
        return built[-1]

    return sequence(detector=factory, **kwargs), built


def settle(seq, built, t, kappa=(0.0, -2.0)):
    built[-1].ready = True
    return seq.curvature(t, *kappa)


def test_the_detector_is_a_parameter_and_sees_each_held_state():
    settings = SequenceSettings(criteria=SettleCriteria(window=0.2), vent_pressure=0.3 * PSI)
    seq, built = scripted(actuators=[1, 2], pressures=[20.0 * PSI], settings=settings)
    (started,) = seq.start(1.0)
    assert started == StepStarted(1.0, seq.steps[0], 2)
    assert built[0].target == seq.steps[0].command and built[0].started_at == 1.0
    assert built[0].criteria == settings.criteria
    seq.pressures(1.1, (20.0 * PSI, 0.0, 0.0, 0.0))
    assert seq.curvature(1.2, 0.0, -1.0) == []
    assert built[0].pressures == [(1.1, (20.0 * PSI, 0.0, 0.0, 0.0))]
    events = settle(seq, built, 1.3)
    assert [type(e) for e in events] == [StepFinished, Resting]
    assert events[0].sample.accepted and events[0].sample.kappa_y == -2.0
    # The rest: vented, the settle criteria with vent_pressure as the pressure tolerance.
    assert seq.resting and seq.command == VENTED and seq.step is None
    assert built[1].target == VENTED and built[1].started_at == 1.3
    assert built[1].criteria == dataclasses.replace(settings.criteria,
                                                    pressure_tolerance=0.3 * PSI)
    (started,) = settle(seq, built, 2.0)
    assert started == StepStarted(2.0, seq.steps[1], 2)
    assert seq.command == seq.steps[1].command and len(built) == 3
    events = settle(seq, built, 2.5, kappa=(2.0, 0.0))
    assert [type(e) for e in events] == [StepFinished, Finished]
    assert events[1].outcome is Outcome.SUCCEEDED and events[1].at == 2.5


def test_settings_replaced_while_running_apply_from_the_next_hold():
    seq, built = scripted(actuators=[1], pressures=[15.0 * PSI, 20.0 * PSI])
    seq.start(0.0)
    wider = SettleCriteria(window=1.0)
    seq.settings = SequenceSettings(criteria=wider, stale_timeout=2.0)
    assert built[0].criteria == SettleCriteria()
    settle(seq, built, 0.5)
    assert built[1].criteria == wider
    # The stale timeout applies from the next tick on.
    seq.pressures(0.5, VENTED)
    assert seq.tick(2.4, True) == []


def test_a_non_finite_curvature_is_no_reading():
    seq, built = scripted()
    seq.start(0.0)
    assert seq.curvature(0.1, math.nan, 0.0) == [] and seq.curvature(0.1, 0.0, math.inf) == []
    assert seq.readings.curvature_at is None and built[0].curvature == []


def test_bad_construction_is_refused_naming_field_and_unit():
    steps = plan_steps([1], [], MAX_P)
    with pytest.raises(ValueError, match='steps: a learning sequence needs at least one step'):
        LearningSequence((), 3.0, R, L, SEGMENT)
    with pytest.raises(ValueError, match='settle_timeout .*s'):
        LearningSequence(steps, 0.0, R, L, SEGMENT)
    with pytest.raises(ValueError, match='radius .*m'):
        LearningSequence(steps, 3.0, -R, L, SEGMENT)
    with pytest.raises(ValueError, match='vent_pressure .*Pa'):
        SequenceSettings(vent_pressure=0.0)
    with pytest.raises(ValueError, match='pressures must have 4 values in Pa, got 3'):
        LearningSequence(steps, 3.0, R, L, SEGMENT).pressures(0.0, [1.0, 2.0, 3.0])
    seq = LearningSequence(steps, 3.0, R, L, SEGMENT)
    seq.start(0.0)
    with pytest.raises(RuntimeError, match='started already'):
        seq.start(1.0)

