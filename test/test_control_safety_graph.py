"""Graph tests of the controller at its boundaries: bad references, sign flips and ownership."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.action import ActionClient

from skin_interfaces.action import LearnStiffness
from skin_model.defaults import MAX_PRESSURE
from skin_ros.diagnostics import status_values
from skin_ros.messages import curvature_message
from skin_ros.names import CURVATURE_REFERENCE, SegmentNames
from skin_testing.control_stack import ControlStack, write_stack

pytestmark = pytest.mark.graph
SAFE = SegmentNames('safe', 'seg0')


@pytest.fixture
def stack(graph, tmp_path):
    config = write_stack(tmp_path, 'safe', [{'name': 'seg0', 'material': 'dragon_skin_10_slow'}])
    stack = ControlStack(graph, config, 'safe', ['seg0'],
                         reference={'profile': 'steps', 'points': [0.0, 0.5, 0.0]},
                         controllers={'controller': {'mode': 'ff_fb'}})
    # The configured model is latched at start-up: no learning is needed to control.
    assert graph.probe.spin_until(lambda: bool(stack.models['seg0']), 40.0), 'no model'
    assert graph.probe.spin_until(lambda: bool(stack.records['seg0'].reference), 20.0)
    return stack


def test_bad_references_are_refused_and_nothing_leaves_the_bounds(graph, stack):
    probe = graph.probe
    response = stack.enable('controller', 'seg0')
    assert response.success, response.message
    stack.stop_reference()
    publisher = probe.node.create_publisher(Vector3Stamped, SAFE.curvature_reference, 10)

    def reference(kx, ky):
        publisher.publish(curvature_message(Time(), SAFE.frame, (kx, ky)))

    reference(0.8, 0.0)
    record = stack.records['seg0']
    assert probe.spin_until(lambda: record.applied and record.applied[-1][1][3] > 0.0, 5.0)
    for bad in [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0), (1e300, 0.0), (0.0, -1e9)]:
        reference(*bad)
        probe.spin_for(0.1)  # one control period under the bad reference
    status = stack.status('controller', 'seg0')
    assert probe.spin_until(
        lambda: (s := stack.status('controller', 'seg0')) is not None
        and int(status_values(s)['inputs_refused']) >= 5, 5.0), status
    assert f'{CURVATURE_REFERENCE} refused' in stack.status('controller', 'seg0').message
    # The last good reference stays: actuator 4 still bends towards +0.8 1/m.
    assert record.applied[-1][1][3] > 0.0 and record.applied[-1][1][1] == 0.0
    # Flipping sign every cycle, and beyond reach: at least 60 flips, and until the probe has
    # taken 250 of the driver's applied samples meanwhile (1000 values), so the bounds below are
    # checked on what the flips made. The driver publishes 10 a flip, but a loaded probe once
    # took 224 in the whole test: a count of flips is not a count of samples.
    flipping, index = len(record.applied), 0
    while index < 60 or len(record.applied) - flipping < 250:
        assert index < 600, f'{len(record.applied) - flipping} applied samples in {index} flips'
        sign = 1.0 if index % 2 else -1.0
        reference(sign * 4.0, -sign * 4.0)
        probe.spin_for(0.1)
        index += 1
    values = [p for _, applied in record.applied for p in applied]
    assert all(math.isfinite(p) and 0.0 <= p <= MAX_PRESSURE for p in values)
    assert stack.enable('controller', 'seg0', on=False).success


def test_the_controller_and_the_learner_never_hold_the_segment_together(graph, stack):
    probe = graph.probe
    client = ActionClient(probe.node, LearnStiffness, SAFE.learn_stiffness)
    assert probe.spin_until(client.server_is_ready, 15.0)
    # Learning first: enabling the controller meanwhile is refused, naming the learner.
    result = stack.begin_learning('seg0')
    response = stack.enable('controller', 'seg0')
    assert not response.success and f'held by {SAFE.node("learner")}' in response.message, response
    assert probe.spin_until(result.done, 90.0) and result.result().result.success
    # Then control: a learning goal meanwhile is refused, naming the controller.
    response = stack.enable('controller', 'seg0')
    assert response.success, response.message
    goal = client.send_goal_async(LearnStiffness.Goal())
    assert probe.spin_until(goal.done, 10.0)
    assert not goal.result().accepted
    learner = stack.status('learner', 'seg0')
    assert probe.spin_until(
        lambda: f'held by {SAFE.node("controller")}' in stack.status('learner', 'seg0').message,
        5.0), learner
    assert stack.enable('controller', 'seg0', on=False).success
