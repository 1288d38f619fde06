"""Tier 2: the tip node in this process: refused targets, references from models, stale bends."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
import pytest
from rclpy.time import Time

from skin_control.tip import Tip
from skin_interfaces.msg import SegmentModel
from skin_model.stack import tip_position
from skin_ros.messages import curvature_message
from skin_ros.names import DIAGNOSTICS, RobotNames
from skin_ros.qos import LATCHED_QOS
from skin_ros.sample_time import age
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')


def target(point, frame=ROBOT.base_frame):
    msg = PointStamped()
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = point
    return msg


@pytest.fixture
def rig(ros):
    node = ros.make(Tip)
    helper = ros.helper
    references = []
    helper.create_subscription(Vector3Stamped, SEG.curvature_reference,
                               references.append, 10)
    diagnostics = []
    helper.create_subscription(DiagnosticArray, DIAGNOSTICS, diagnostics.append, 10)
    targets = helper.create_publisher(PointStamped, ROBOT.tip_target, 10)
    model = helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)
    return node, references, diagnostics, targets, model


@pytest.mark.parametrize(('point', 'frame', 'message'), [
    ((0.0, 0.0, 0.1), 'world', f"frame 'world' is not '{ROBOT.base_frame}'"),
    ((math.nan, 0.0, 0.1), ROBOT.base_frame, 'is not finite (m)'),
    ((0.0, 0.0, 5.0), ROBOT.base_frame, 'more than twice the stack'),
])
def test_bad_targets_are_refused_with_a_reason(ros, rig, point, frame, message):
    node, references, _, targets, _ = rig
    targets.publish(target(point, frame))
    assert ros.spin_until(lambda: node.refusals.total, 3.0)
    assert f'{ROBOT.tip_target} refused' in node.refusals.last
    assert message in node.refusals.last and node.target is None and references == []


def test_a_target_becomes_references_once_the_model_is_known(ros, rig):
    node, references, _, targets, model = rig
    goal = tip_position([(1.0, 0.0)], [0.1])
    targets.publish(target(tuple(float(v) for v in goal)))
    assert ros.spin_until(lambda: node.target is not None, 3.0)
    ros.spin_for(0.3)
    assert references == []  # what the segment reaches is not known yet: nothing commanded
    model.publish(SegmentModel(radius=0.0175, length=0.1, rest_lengths=[0.1] * 4,
                               bending_stiffness=0.065))
    assert ros.spin_until(lambda: len(references) > 2, 3.0)
    assert (references[-1].vector.x, references[-1].vector.y) == pytest.approx((1.0, 0.0),
                                                                                abs=1e-4)


def test_a_stale_curvature_gives_no_tip_position(ros, rig):
    node, _, diagnostics, targets, model = rig
    helper = ros.helper
    positions = []
    helper.create_subscription(PointStamped, ROBOT.tip_position, positions.append, 10)
    curvature = helper.create_publisher(Vector3Stamped, SEG.curvature, 10)
    model.publish(SegmentModel(radius=0.0175, length=0.1, rest_lengths=[0.1] * 4,
                               bending_stiffness=0.065))
    targets.publish(target((0.0, 0.0, 0.1)))
    sample = curvature_message(Time().to_msg(), SEG.frame, (0.5, 0.0))
    publishing = [True]
    helper.create_timer(0.02, lambda: publishing[0] and curvature.publish(sample))
    assert ros.spin_until(lambda: len(positions) > 3, 5.0)

    publishing[0] = False  # the estimator stops
    limit = node.settings.values.stale_after
    assert ros.spin_until(lambda: 'stale' in node.unknown, 3.0 + limit)
    last_heard = node.segments[0].curvature_at
    count = len(positions)
    ros.spin_for(3.0 / node.settings.values.rate)  # three ticks: none may publish a position
    # Every position is from a tick within stale_after of the last curvature the node heard.
    for position in positions:
        old = age(Time.from_msg(position.header.stamp), last_heard)
        assert old <= limit, f'a position {old:.2f} s after the last curvature'
    assert len(positions) == count and node.position is None

    def warned() -> bool:
        return any(s.level == DiagnosticStatus.WARN
                   and f'curvature of {SEG.segment} stale' in s.message
                   for array in diagnostics for s in array.status)

    assert ros.spin_until(warned, 3.0), [s.message for a in diagnostics for s in a.status]
    publishing[0] = True  # fresh again: the position is back
    assert ros.spin_until(lambda: len(positions) > count, 3.0) and node.unknown == ''
