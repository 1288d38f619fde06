"""
Graph tests of state and stiffness estimation on the sim backend, Dragon Skin and Smooth-Sil.

One graph serves the whole module: a stack (driver, estimator, learner) per preset under its own
robot name, so both presets run the same checks side by side. The checks run in file order
against it: 2019 Table I states, the default learning sequence (one preset through a client that
knows only docs/design.md §3-4), a cancel mid-sequence, and the driver restarting under a running
goal.
"""

import json
import math
import signal
import time

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.action import ActionClient
from std_msgs.msg import String

from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_ros.names import DIAGNOSTICS, PRESSURE_MEASURED, SENSORS_RAW
from skin_testing.estimation_stack import (
    curvature_errors,
    hold_for_estimates,
    latched_qos,
    mean_truth,
    PSI,
    settle,
    Stack,
    TABLE_I,
    TABLE_I_BOUND,
    write_experiment,
)
from skin_testing.graph import Graph

pytestmark = pytest.mark.graph

#: True K_b (N m^2) of the sim's presets, the 2019 §V-B learned values.
PRESETS = {'dragon': ('dragon_skin_10_slow', 0.065), 'smooth': ('smooth_sil_935', 0.105)}
CLIENT = ('-m', 'skin_testing.design_client')
#: Estimates each Table I state is judged over.
ESTIMATES = 50



@pytest.fixture(scope='module')
def presets(tmp_path_factory):
    directory = tmp_path_factory.mktemp('presets')
    graph = Graph(directory)
    stacks = {}
    try:
        for robot, (material, _) in PRESETS.items():
            config = write_experiment(directory, robot, material=material)
            stacks[robot] = Stack(graph, config, robot)
        graph.diagnostics = graph.probe.collect(DiagnosticArray, DIAGNOSTICS)
        assert graph.probe.spin_until(
            lambda: all(s.geometry and s.model for s in stacks.values()), 40.0), \
            'estimators did not learn the start-up geometry'
        yield graph, stacks
    finally:
        problems = graph.close()
    if problems:
        pytest.fail('\n\n'.join(problems))


@pytest.fixture(scope='module')
def table_i(presets):
    """Run the seven 2019 Table I states on every preset at once; errors per state."""
    graph, stacks = presets
    probe = graph.probe
    results = {robot: [] for robot in stacks}
    for state in TABLE_I:
        # Once the true bend has settled, the errors are taken over the next 50 estimates (0.5 s
        # at 100 Hz; counted, not timed, so a loaded machine cannot thin the sample), every
        # estimate against the truth of its cycle.
        settle([(s, state) for s in stacks.values()], probe)
        marks = {r: (len(s.curvature), len(s.truth)) for r, s in stacks.items()}
        hold_for_estimates([(s, state) for s in stacks.values()], ESTIMATES, probe)
        for robot, stack in stacks.items():
            estimates = stack.curvature[marks[robot][0]:]
            truths = stack.truth[marks[robot][1]:]
            errors = curvature_errors(estimates, truths)
            results[robot].append((state, mean_truth(truths), max(errors, default=math.inf),
                                   len(estimates)))
    settle([(s, (0, 0, 0, 0)) for s in stacks.values()], probe)
    for robot, rows in results.items():
        for state, truth, error, count in rows:
            print(f'{robot} {state} psi: truth ({truth[0]:+.2f}, {truth[1]:+.2f}) 1/m, '
                  f'max error {error:.3f} 1/m over {count} estimates')
    return results


@pytest.mark.parametrize('robot', list(PRESETS))
def test_table_i_error_never_above_bound(table_i, robot):
    for state, truth, error, count in table_i[robot]:
        assert count >= ESTIMATES, f'{robot} {state}: only {count} estimates'
        assert error <= TABLE_I_BOUND, f'{robot} {state}: truth {truth}, max error {error:.3f}'


def run_goal(graph, stack, goal, feedback):
    probe = graph.probe
    stack.wait_learner_ready(graph.diagnostics)
    client = ActionClient(probe.node, LearnStiffness, stack.names.learn_stiffness)
    assert probe.spin_until(client.server_is_ready, 15.0)
    future = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(
        (time.monotonic(), f.feedback)))
    assert probe.spin_until(future.done, 10.0)
    return client, future.result()


def test_default_sequence_learns_the_stiffness(presets):
    graph, stacks = presets
    probe = graph.probe
    dragon, smooth = stacks['dragon'], stacks['smooth']
    # Dragon Skin through a separate process that knows only docs/design.md §3-4 ...
    client = graph.start_python('design_client', *CLIENT, dragon.ns, '90')
    # ... and Smooth-Sil through the probe, at the same time.
    feedback = []
    _, handle = run_goal(graph, smooth, LearnStiffness.Goal(), feedback)
    assert handle.accepted
    started = time.monotonic()
    result_future = handle.get_result_async()
    assert probe.spin_until(result_future.done, 60.0), 'no result from the Smooth-Sil learner'
    smooth_time = time.monotonic() - started
    assert probe.spin_until(lambda: not client.alive(), 90.0), 'design client did not finish'
    assert client.popen.returncode == 0, client.stderr()
    report = json.loads(client.stdout().strip().splitlines()[-1])

    figures = []
    # DESIGN-only client: learn_geometry, curvature subscription, learn_stiffness.
    assert report['geometry']['success'], report['geometry']
    assert abs(report['geometry']['radius'] - 0.0175) < 0.5e-3
    assert report['curvature_messages'] > 100 and report['curvature_finite']
    assert report['curvature_frame'] == dragon.names.frame
    assert report['accepted']
    assert report['feedback_steps'] == list(range(1, 13))
    dragon_kb = report['result']['bending_stiffness']
    figures.append(f"dragon: K_b {dragon_kb * 1e3:.1f} kN mm^2 (true 65.0), "
                   f"{len(report['result']['samples'])} samples, "
                   f"{report['learn_seconds']:.1f} s")
    smooth_result = result_future.result().result
    figures.append(f'smooth: K_b {smooth_result.bending_stiffness * 1e3:.1f} kN mm^2 (true '
                   f'105.0), {len(smooth_result.samples)} samples, {smooth_time:.1f} s; '
                   f'{smooth_result.message}')
    print('\n'.join(figures))
    # Feedback after every step, 12 of them, numbered, whether accepted or not.
    assert [f.step for _, f in feedback] == list(range(1, 13))
    assert all(f.total_steps == 12 for _, f in feedback)
    assert [f.actuator for _, f in feedback] == [1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
    for _, f in feedback:
        assert f.accepted == math.isfinite(f.sample)
        assert f.accepted or f.note
    assert report['result']['success']
    assert dragon_kb == pytest.approx(PRESETS['dragon'][1], rel=0.10)
    assert smooth_result.success, smooth_result.message
    assert smooth_result.bending_stiffness == pytest.approx(PRESETS['smooth'][1], rel=0.10)
    # The learned model is latched for the controller.
    for stack, learned in ((dragon, dragon_kb), (smooth, smooth_result.bending_stiffness)):
        assert probe.spin_until(
            lambda s=stack: s.model[-1].stiffness_source == SegmentModel.LEARNED, 5.0)
        assert stack.model[-1].bending_stiffness == pytest.approx(learned, rel=1e-12)


def test_cancel_mid_sequence_vents_within_one_control_period(presets):
    graph, stacks = presets
    probe = graph.probe
    stack = stacks['dragon']
    feedback = []
    _, handle = run_goal(graph, stack, LearnStiffness.Goal(), feedback)
    assert handle.accepted
    assert probe.spin_until(lambda: len(feedback) >= 2, 30.0), 'no second step'
    # Mid-step: the third pressure (22 psi) is being held.
    assert probe.spin_until(lambda: max(stack.measured[-1][1]) > 10.0 * PSI, 5.0)
    at_cancel = stack.measured[-1][1]
    assert max(at_cancel) > 10.0 * PSI, at_cancel
    asked = time.time()
    cancel = handle.cancel_goal_async()
    assert probe.spin_until(cancel.done, 5.0)
    result = handle.get_result_async()
    assert probe.spin_until(result.done, 5.0)
    assert result.result().status == GoalStatus.STATUS_CANCELED
    assert 'canceled after 2 of 12 steps' in result.result().result.message
    # The result can reach the probe before the vent command does (two topics): wait for it.
    assert probe.spin_until(lambda: any(t >= asked and v == [0.0] * 4
                                        for t, v in stack.commands[-20:]), 3.0), \
        'no vent command after the cancel'
    commands = [(t, v) for t, v in stack.commands if t >= asked]
    vents = [t for t, v in commands if v == [0.0] * 4]
    # One control period (0.1 s), plus a stated margin of 0.1 s for the cancel request's and the
    # command's DDS hops on a loaded 2-core machine.
    assert vents and vents[0] - asked <= 0.1 + 0.1, f'vent {vents[:1]} s after {asked}'
    first_vent = next(i for i, (_, v) in enumerate(commands) if v == [0.0] * 4)
    assert all(v == [0.0] * 4 for _, v in commands[first_vent:])
    # The regulators open their vents at once; the air takes its time (the sim's vent_time).
    assert probe.spin_until(lambda: max(stack.measured[-1][1]) < 0.5 * PSI, 3.0)
    after = [(t, max(v)) for t, v in stack.measured if t >= asked]
    vented_at = next(t for t, p in after if p < 0.5 * PSI)
    falling = [p for t, p in after if t >= asked + 0.1]
    print(f'cancel: commanded 0 Pa {1e3 * (vents[0] - asked):.0f} ms after the request, '
          f'measured {falling[0] / PSI:.2f} psi one period later (from {max(at_cancel) / PSI:.1f}'
          f' psi), below 0.5 psi after {vented_at - asked:.2f} s')
    # Venting is under way within one control period and the pressures only fall from there.
    assert falling[0] < max(at_cancel)
    assert all(b <= a + 0.2 * PSI for a, b in zip(falling, falling[1:], strict=False))
    assert vented_at - asked < 1.5


def test_driver_restart_aborts_the_goal_and_the_estimator_resumes(presets):
    graph, stacks = presets
    probe = graph.probe
    stack = stacks['smooth']
    feedback = []
    _, handle = run_goal(graph, stack, LearnStiffness.Goal(), feedback)
    assert handle.accepted
    assert probe.spin_until(lambda: len(feedback) >= 1, 30.0)
    stack.driver.kill()  # a crash: no clean-up, no vent from the driver itself
    result = handle.get_result_async()
    assert probe.spin_until(result.done, 5.0)
    response = result.result()
    assert response.status == GoalStatus.STATUS_ABORTED
    assert f'stale readings: no {PRESSURE_MEASURED} for' in response.result.message
    assert stack.commands[-1][1] == [0.0] * 4 or probe.spin_until(
        lambda: stack.commands[-1][1] == [0.0] * 4, 1.0)

    def estimator_says(text):
        status = stack.status(graph.diagnostics, 'estimator')
        return status is not None and text in status.message

    assert probe.spin_until(lambda: estimator_says(f'stale: no {SENSORS_RAW}'), 5.0)
    mark = len(stack.curvature)
    stack.driver = stack.start_driver(name='smooth_driver_restarted')
    assert probe.spin_until(lambda: len(stack.curvature) > mark + 20, 30.0), \
        'the estimator did not resume after the driver came back'
    assert probe.spin_until(lambda: estimator_says('ok'), 5.0)


def test_learner_vents_and_releases_on_the_way_out(presets):
    graph, stacks = presets
    probe = graph.probe
    stack = stacks['dragon']
    owner = probe.collect(String, stack.names.owner, latched_qos())
    feedback = []
    _, handle = run_goal(graph, stack, LearnStiffness.Goal(), feedback)
    assert handle.accepted
    assert probe.spin_until(lambda: len(feedback) >= 1, 30.0)
    learner = stack.names.node('learner')
    assert probe.spin_until(lambda: owner and owner[-1].data == learner, 5.0), \
        [m.data for m in owner]
    assert max(stack.commands[-1][1]) > 0.0
    stopped = time.time()
    stack.learner.send_signal(signal.SIGINT)
    assert probe.spin_until(lambda: stack.commands[-1][1] == [0.0] * 4, 3.0), \
        'no vent from the stopping learner'
    vented = next(t for t, v in stack.commands if t >= stopped and v == [0.0] * 4)
    assert probe.spin_until(lambda: owner[-1].data == '', 3.0)
    assert stack.learner.stop() == 0
    print(f'learner SIGINT: vent command {1e3 * (vented - stopped):.0f} ms after the signal')
    # Leave the stack as the other tests expect it, whatever order they run in.
    mark = len(graph.diagnostics)  # the stopped learner's last word was 'ready' too
    stack.learner = stack.start_learner(name='dragon_learner_restarted')
    stack.wait_learner_ready(graph.diagnostics, since=mark)
