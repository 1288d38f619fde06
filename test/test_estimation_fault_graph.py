"""
Graph test: a stiffness no preset uses is learned, and a dead vertical sensor is survived.

Two stacks share one graph: ``custom``, a Dragon Skin segment whose true K_b (45 kN mm^2) is no
preset's, runs the default learning sequence; meanwhile ``faulty`` loses its v2 sensor board 10 s
of simulated time after start-up (a sim.faults entry, after the start-up geometry is learned).
With v2 dead, kappa_x is observable only while sensor 4 is stretched (kappa_x < 0); elsewhere the
estimator must publish nothing and say why.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.action import ActionClient

from skin_interfaces.action import LearnStiffness
from skin_ros.names import DIAGNOSTICS
from skin_testing.estimation_stack import (
    curvature_errors,
    hold,
    hold_for_estimates,
    hold_until,
    mean_truth,
    settle,
    Stack,
    TABLE_I_BOUND,
    write_experiment,
)

pytestmark = pytest.mark.graph

CUSTOM_KB = 0.045  # N m^2: softer than any preset (Dragon Skin 65, foam 90, Smooth-Sil 105)
FAULT_AT = 10.0  # s of simulated time, the driver's since start-up at time_scale 1


def test_custom_stiffness_and_a_dead_vertical_sensor(graph, tmp_path, reliability):
    custom = Stack(graph, write_experiment(
        tmp_path, 'custom', truth={'bending_stiffness': CUSTOM_KB}), 'custom')
    faulty = Stack(graph, write_experiment(
        tmp_path, 'faulty',
        faults=[{'kind': 'sensor_dead', 'at': FAULT_AT, 'segment': 0, 'sensor': 1}]),
        'faulty', learner=False)
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)
    assert probe.spin_until(lambda: custom.geometry and custom.model and faulty.geometry, 40.0)

    # --- a stiffness no preset uses, by the default sequence ------------------------------------
    custom.wait_learner_ready(diagnostics)
    client = ActionClient(probe.node, LearnStiffness, custom.names.learn_stiffness)
    assert probe.spin_until(client.server_is_ready, 15.0)
    feedback = []
    goal = client.send_goal_async(LearnStiffness.Goal(),
                                  feedback_callback=lambda f: feedback.append(f.feedback))
    assert probe.spin_until(goal.done, 10.0) and goal.result().accepted
    started = time.monotonic()
    result = goal.result().get_result_async()
    assert probe.spin_until(result.done, 60.0)
    elapsed = time.monotonic() - started
    learned = result.result().result
    print(f'custom: K_b {learned.bending_stiffness * 1e3:.1f} kN mm^2 (true {CUSTOM_KB * 1e3:.1f})'
          f', {len(learned.samples)} samples, {elapsed:.1f} s: {learned.message}')
    assert [f.step for f in feedback] == list(range(1, 13))
    assert learned.success, learned.message
    assert learned.bending_stiffness == pytest.approx(CUSTOM_KB, rel=0.10)

    # --- the dead sensor -------------------------------------------------------------------
    def v2_dead():
        status = faulty.status(diagnostics, 'estimator')
        return status is not None and any(
            kv.key == 'sensor_v2' and 'below the calibrated range' in kv.value
            for kv in status.values)

    assert probe.spin_until(v2_dead, FAULT_AT + 10.0), 'v2 never reported dead'
    figures = []
    worst = 0.0
    for state, observable in [((0, 22, 0, 0), True), ((0, 22, 18, 0), True),
                              ((0, 0, 0, 22), False), ((20, 0, 0, 0), False)]:
        settle([(faulty, state)], probe)
        mark_estimates, mark_truth, mark_diag = (len(faulty.curvature), len(faulty.truth),
                                                 len(diagnostics))
        if observable:  # judged over 100 estimates, however long a loaded machine takes
            hold_for_estimates([(faulty, state)], 100, probe)
        else:
            # Once the estimator says why it withholds the curvature none may come (before,
            # an estimator lagging behind the settled truth still gives the last state's).
            def withheld(since=mark_diag):
                status = faulty.status(diagnostics[since:], 'estimator')
                return status is not None and 'unobservable' in status.message

            hold_until([(faulty, state)], withheld, probe, 10.0,
                       f'the estimator never said {state} psi is unobservable')
            mark_estimates, mark_diag = len(faulty.curvature), len(diagnostics)
            hold([(faulty, state)], 1.2, probe)
        estimates = faulty.curvature[mark_estimates:]
        truths = faulty.truth[mark_truth:]
        truth = mean_truth(truths)
        if observable:
            errors = curvature_errors(estimates, truths)
            figures.append(f'v2 dead, {state} psi: truth ({truth[0]:+.2f}, {truth[1]:+.2f}), '
                           f'max error {max(errors):.3f} 1/m over {len(estimates)} estimates')
            worst = max(worst, max(errors))
        else:
            status = faulty.status(diagnostics[mark_diag:], 'estimator')
            figures.append(f'v2 dead, {state} psi: truth ({truth[0]:+.2f}, {truth[1]:+.2f}), '
                           f'{len(estimates)} estimates; diagnostics: '
                           f'{status.message if status else None}')
            assert estimates == [], figures[-1]
            assert status is not None and status.level == b'\x02', figures[-1]
            assert 'kappa_x unobservable: sensor 2 is invalid and sensor 4 is not stretched' \
                in status.message, figures[-1]
            assert 'v2: ' in status.message and 'mm is below the calibrated range' \
                in status.message, figures[-1]
    settle([(faulty, (0, 0, 0, 0))], probe)
    print('\n'.join(figures))
    assert all(math.isfinite(c.vector.x) for c in faulty.curvature)
    reliability.row('device', 'sensor v2 dies (reads 0 IC) at 10 s of a sim session',
                    "the estimator names v2 below the calibrated range; curvature from the sane "
                    "sensors where observable (max error beside 2018 Table I's bound), withheld "
                    'with ERROR where not', worst, '1/m', TABLE_I_BOUND)
