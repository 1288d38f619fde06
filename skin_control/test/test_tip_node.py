"""Tier 2: the tip node in this process: targets refused with a reason, references from models."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
import pytest
from ros_fixtures import open_ros

from skin_control.tip import Tip
from skin_interfaces.msg import SegmentModel
from skin_model.stack import tip_position
from skin_ros.qos import LATCHED_QOS

ros = pytest.fixture(open_ros, name='ros')


def target(point, frame='skin/base'):
    msg = PointStamped()
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = point
    return msg


@pytest.fixture
def rig(ros):
    node = ros.make(Tip)
    helper = ros.helper
    references = []
    helper.create_subscription(Vector3Stamped, '/skin/seg0/curvature/reference',
                               references.append, 10)
    diagnostics = []
    helper.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    targets = helper.create_publisher(PointStamped, '/skin/tip/target', 10)
    model = helper.create_publisher(SegmentModel, '/skin/seg0/model', LATCHED_QOS)
    return node, references, diagnostics, targets, model


@pytest.mark.parametrize(('point', 'frame', 'message'), [
    ((0.0, 0.0, 0.1), 'world', "frame 'world' is not 'skin/base'"),
    ((math.nan, 0.0, 0.1), 'skin/base', 'is not finite (m)'),
    ((0.0, 0.0, 5.0), 'skin/base', 'more than twice the stack'),
])
def test_bad_targets_are_refused_with_a_reason(ros, rig, point, frame, message):
    node, references, _, targets, _ = rig
    targets.publish(target(point, frame))
    assert ros.spin_until(lambda: node.refusals.total, 3.0)
    assert '/skin/tip/target refused' in node.refusals.last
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
