"""Tier 2: what SkinNode changes of rclpy's Node, in this process."""

from __future__ import annotations

import functools

import pytest
from rclpy.event_handler import EventHandler, PublisherEventCallbacks
from ros_fixtures import open_ros
from std_msgs.msg import Float64MultiArray

from skin_ros.qos import STREAM_PUBLISHER_QOS, STREAM_QOS
from skin_ros.runner import SkinNode

ros = pytest.fixture(open_ros, name='ros')


def handlers(node: SkinNode) -> int:
    return sum(isinstance(w, EventHandler) for w in node.waitables)


def test_publishers_carry_no_default_qos_event_handlers_but_subscriptions_keep_theirs(ros):
    node = ros.make(functools.partial(SkinNode, 'subject'))
    assert handlers(node) == 0  # /parameter_events, rclpy's own publisher, too
    node.create_publisher(Float64MultiArray, 'out', STREAM_PUBLISHER_QOS)
    assert handlers(node) == 0
    # The reader side keeps rclpy's warnings of an incompatible QoS or type.
    node.create_subscription(Float64MultiArray, 'in', lambda _: None, STREAM_QOS)
    assert handlers(node) == 2
    # Handlers a publisher asks for are still made.
    node.create_publisher(Float64MultiArray, 'watched', STREAM_PUBLISHER_QOS,
                          event_callbacks=PublisherEventCallbacks(matched=lambda _: None))
    assert handlers(node) == 5  # matched, and the defaults an explicit set keeps
