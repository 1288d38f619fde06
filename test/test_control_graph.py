"""
Graph tests of curvature control on the sim backend: the 2019 §V-B and §V-C findings as orderings.

One graph serves the module. First a Dragon Skin 10 Slow and a Smooth-Sil 935 segment, each with
its driver, estimator, learner and a reference node: both learn their stiffness, then each of
four controllers (generalized ff, learned ff, fb, ff_fb) in turn is started, tracks the same
staircase on both at once, and is stopped. Then the two-segment stack of 2019 §V-C learns base
first, then top, and both its ff_fb controllers, started then, track together. Figures are
skin_model.metrics on the estimated curvature, as the paper measured with its sensors; the
steady-state bound is on the simulator's ground truth. Every figure is printed (pytest -s).
"""

from __future__ import annotations

import math

import pytest

from skin_model.defaults import MAX_PRESSURE
from skin_testing.control_stack import CONTROLLERS, ControlStack, judge, write_stack
from skin_testing.graph import Graph

# The module's graph runs about 220 s of real-time plant (learning, four controllers' staircases,
# the stack's learning and run) in its fixture, which pytest-timeout counts to the first test.
# A campaign: make campaign runs it alone (CI after make test).
pytestmark = [pytest.mark.graph, pytest.mark.campaign, pytest.mark.timeout(600)]

PRESETS = {'dragon': 'dragon_skin_10_slow', 'smooth': 'smooth_sil_935'}
#: The test's staircase (2019 Fig 5, shorter): each axis to +1 1/m, back through 0 to -1 1/m.
STAIRCASE = {'profile': 'staircase', 'step': 1.0, 'levels': 1, 'dwell': 3.0, 'axes': ['x', 'y']}
DURATION = 10 * STAIRCASE['dwell']  # the rest, 8 levels, the last hold
#: 2019 §V-C: the stack's references were kept within what both segments reach.
STACK_SCALE = 0.75


def run_profile(graph, stacks, controller):
    """Start and enable ``controller`` on every segment, run the staircase once, judge each."""
    for stack in stacks:
        if controller not in stack.controllers:
            # Started for its run only: three idle controllers per segment beside it would
            # take every curvature sample for nothing, on the two cores the plants run on.
            stack.start_controller(controller, CONTROLLERS[controller])
    for stack in stacks:
        for segment in stack.segments:
            response = stack.enable(controller, segment)
            assert response.success, response.message
    started = {stack.robot: stack.start_reference() for stack in stacks}
    graph.probe.spin_for(DURATION + 0.5)  # the run itself: its length is the profile's
    for stack in stacks:
        stack.wait_recorded(started[stack.robot] + DURATION)
    judged = {}
    for stack in stacks:
        stack.stop_reference()
        for segment in stack.segments:
            assert stack.enable(controller, segment, on=False).success
            start = started[stack.robot]
            record = stack.records[segment]
            judged[(stack.robot, segment)] = (judge(record, start, start + DURATION),
                                              judge(record, start, start + DURATION, truth=True))
        stack.stop_controller(controller)
    return judged


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    directory = tmp_path_factory.mktemp('control')
    graph = Graph(directory)
    try:
        stacks = []
        for robot, material in PRESETS.items():
            config = write_stack(directory, robot, [{'name': 'seg0', 'material': material}])
            stacks.append(ControlStack(graph, config, robot, ['seg0'], reference=STAIRCASE,
                                       controllers={}))
        # Both learn at once: each has its own plant.
        futures = {stack.robot: stack.begin_learning('seg0') for stack in stacks}
        assert graph.probe.spin_until(lambda: all(f.done() for f in futures.values()), 90.0)
        learned = {robot: future.result().result for robot, future in futures.items()}
        results = {}
        for controller in CONTROLLERS:
            for (robot, _), figures in run_profile(graph, stacks, controller).items():
                results[(robot, controller)] = figures
        applied = [p for stack in stacks for _, values in stack.records['seg0'].applied
                   for p in values]
        for stack in stacks:
            stack.stop()

        # 2019 §V-C: Smooth-Sil 935 at the base, Dragon Skin 10 Slow on top.
        config = write_stack(directory, 'stack', [
            {'name': 'seg0', 'material': 'smooth_sil_935'},
            {'name': 'seg1', 'material': 'dragon_skin_10_slow'}])
        stack = ControlStack(graph, config, 'stack', ['seg0', 'seg1'],
                             reference={**STAIRCASE, 'scales': [STACK_SCALE]}, controllers={})
        for segment in ('seg0', 'seg1'):  # base first, then top
            result = stack.learn(segment)
            assert result.success, result.message
            learned[('stack', segment)] = result
        results.update({(f'stack/{segment}', 'ff_fb'): figures for (_, segment), figures
                        in run_profile(graph, [stack], 'ff_fb').items()})
        applied += [p for segment in ('seg0', 'seg1')
                    for _, values in stack.records[segment].applied for p in values]
        report(learned, results)
        yield {'learned': learned, 'results': results, 'applied': applied}
    finally:
        problems = graph.close()
    if problems:
        pytest.fail('\n\n'.join(problems))


def report(learned, results):
    for name, result in learned.items():
        print(f'{name}: learned K_b {result.bending_stiffness * 1e3:.1f} kN mm^2 '
              f'({result.message})')
    for (robot, controller), (estimated, truth) in results.items():
        print(f'{robot:11s} {controller:15s} error/s {estimated.error_per_second:.3f} 1/m '
              f'(truth {truth.error_per_second:.3f}), settling {estimated.settling_time:.2f} s '
              f'({len(estimated.settled)}/{len(estimated.steps)} steps settled), steady error '
              f'vs truth max {truth.steady_error:.2f} 1/m, overshoot {estimated.overshoot:.2f}')


def error(runs, robot, controller):
    return runs['results'][(robot, controller)][0].error_per_second


def test_generalized_ff_is_worse_on_smooth_sil_than_on_dragon_skin(runs):
    assert error(runs, 'smooth', 'ff_generalized') > error(runs, 'dragon', 'ff_generalized')


def test_learned_ff_beats_generalized_ff_on_smooth_sil(runs):
    assert error(runs, 'smooth', 'ff') < error(runs, 'smooth', 'ff_generalized')


#: Why 2019's fb and ff_fb do not beat learned ff here (figures in the closing note).
CALIBRATED = (
    "the simulator's actuators are within 3 % of their fits, and learning calibrates the "
    'feedforward to the estimator (K_b is learned from the estimated curvature), so learned ff '
    "tracks the estimate to its noise, about 0.05-0.07 1/m error/s; fb with the paper's gains "
    "spends about a second per step converging, about 0.2 1/m error/s at 3 s steps. The paper's "
    'feedforward was the worse one.')


@pytest.mark.xfail(strict=True, reason=f'not reproduced: {CALIBRATED}')
@pytest.mark.parametrize('robot', list(PRESETS))
def test_fb_beats_ff_on_average_error(runs, robot):
    assert error(runs, robot, 'fb') < error(runs, robot, 'ff')


@pytest.mark.parametrize('robot', list(PRESETS))
def test_ff_fb_beats_fb(runs, robot):
    assert error(runs, robot, 'ff_fb') < error(runs, robot, 'fb')


@pytest.mark.parametrize('robot', list(PRESETS))
def test_ff_fb_ties_learned_ff(runs, robot):
    """
    Only half of 2019's "ff_fb beats both" reproduces: it beats fb (above), and ties learned ff.

    The feedback finds nothing left to correct in what the estimator sees (see CALIBRATED). Since
    a step runs its own period (PeriodSchedule.steps) the ratio ff_fb / ff was 0.84-1.04 over six
    runs; before, each run's steps waited one random 0-100 ms for the 10 Hz grid and the ratio
    was 0.79-1.41 (1.40 failed CI). The bound is that spread, not a finding.
    """
    assert error(runs, robot, 'ff_fb') < 1.25 * error(runs, robot, 'ff')


@pytest.mark.parametrize('robot', list(PRESETS))
def test_ff_and_ff_fb_settle_faster_than_fb(runs, robot):
    fb = runs['results'][(robot, 'fb')][0].settling_time
    for controller in ('ff', 'ff_fb'):
        assert runs['results'][(robot, controller)][0].settling_time < fb


@pytest.mark.parametrize('robot', [*PRESETS, 'stack/seg0', 'stack/seg1'])
def test_ff_fb_holds_every_step_near_the_truth_and_settles_within_a_second(runs, robot):
    estimated, truth = runs['results'][(robot, 'ff_fb')]
    # 2019 §V-B: the combined controller settled in 1.0 s (Table II); the issue: 0.3 1/m.
    assert len(truth.steps) == 8 and truth.steady_error <= 0.3, \
        (f'{len(truth.steps)} steps of the truth, at {[round(s.start, 2) for s in truth.steps]} s '
         f'to {[s.target for s in truth.steps]} 1/m, over {truth.duration:.2f} s')
    assert len(estimated.settled) >= 7 and estimated.settling_time < 1.0


@pytest.mark.parametrize('segment', ['seg0', 'seg1'])
def test_the_stack_tracks_within_twice_the_single_segment_error(runs, segment):
    single = error(runs, 'smooth' if segment == 'seg0' else 'dragon', 'ff_fb')
    assert error(runs, f'stack/{segment}', 'ff_fb') <= 2.0 * single


def test_no_applied_pressure_ever_left_its_bounds(runs):
    assert len(runs['applied']) > 10000
    assert all(0.0 <= p <= MAX_PRESSURE and math.isfinite(p) for p in runs['applied'])
