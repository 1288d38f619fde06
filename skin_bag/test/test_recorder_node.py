"""Tier 2: the recorder node in this process: its subscriptions' QoS events."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import Log
from rclpy.event_handler import EventHandler
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from skin_bag.recorder import Recorder
from skin_ros.names import ROSOUT, SegmentNames
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
TOPIC = SegmentNames('skin', 'seg0').sensors_raw


def test_a_publisher_the_recorder_cannot_match_is_warned_of_by_topic(ros, tmp_path):
    logs: list[Log] = []
    helper = ros.helper
    helper.create_subscription(Log, ROSOUT, logs.append, 1000)
    helper.create_publisher(Float64MultiArray, TOPIC, QoSProfile(depth=10))  # reliable
    recorder = ros.make(Recorder, {'output': str(tmp_path / 'bag')})
    assert ros.spin_until(lambda: TOPIC in recorder.topics, 10.0)
    # Lost messages and an incompatible QoS, per subscription; rclpy's two defaults are not made.
    handlers = sum(isinstance(w, EventHandler) for w in recorder.waitables)
    assert handlers == 2 * len(recorder.topics)
    # The recorder asked for reliable delivery, which a best-effort publisher cannot give.
    helper.create_publisher(Float64MultiArray, TOPIC,
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert ros.spin_until(lambda: any(TOPIC in log.msg and 'cannot match' in log.msg
                                      for log in logs), 10.0), [log.msg for log in logs]
