"""Tier 2: what SkinNode changes of rclpy's Node, in this process."""

from __future__ import annotations

import functools
import time

import pytest
from rclpy.event_handler import EventHandler, PublisherEventCallbacks
from std_msgs.msg import Float64MultiArray

from skin_ros.qos import STREAM_PUBLISHER_QOS, STREAM_QOS
from skin_ros.runner import SkinNode
from skin_testing.fixtures import open_ros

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


def test_off_sim_time_a_sample_is_timed_when_it_arrived_not_when_it_was_handled(ros):
    """A sample queued behind a busy executor keeps the time the middleware received it."""
    from skin_ros.sample_time import SampleTime

    node = ros.make(functools.partial(SkinNode, 'subject'))
    sample_time = SampleTime(node)
    timed = []
    node.create_subscription(
        Float64MultiArray, 'raw',
        lambda _, info: timed.append((sample_time.of(info), node.get_clock().now())), STREAM_QOS)
    publisher = ros.helper.create_publisher(Float64MultiArray, 'raw', STREAM_PUBLISHER_QOS)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, 5.0)
    sent = node.get_clock().now()
    publisher.publish(Float64MultiArray(data=[1.0]))
    # The executor is busy elsewhere for 0.3 s: the sample waits in the reader's queue.
    time.sleep(0.3)
    assert ros.spin_until(lambda: timed, 5.0)
    (arrival, handled), = timed
    assert (handled - sent).nanoseconds >= 0.3e9
    # Timed at handling it would be the moment handled; received, at least 0.1 s before it.
    assert sent <= arrival and (handled - arrival).nanoseconds >= 0.1e9, \
        'timed at handling, not at arrival'
