"""Tier 2: what SkinNode changes of rclpy's Node, in this process."""

from __future__ import annotations

import functools
import time

import pytest
from rclpy.event_handler import EventHandler, PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String

from skin_ros.context import ContextNode
from skin_ros.diagnostics import Unmatched
from skin_ros.names import CLOCK
from skin_ros.qos import STREAM_PUBLISHER_QOS, STREAM_QOS
from skin_ros.runner import SkinNode
from skin_ros.sample_time import SampleTime
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')


def handlers(node: SkinNode) -> int:
    return sum(isinstance(w, EventHandler) for w in node.waitables)


def test_no_endpoint_carries_default_qos_event_handlers_unless_it_asks(ros):
    node = ros.make(functools.partial(SkinNode, 'subject'))
    assert handlers(node) == 0  # /parameter_events, rclpy's own publisher, too
    node.create_publisher(Float64MultiArray, 'out', STREAM_PUBLISHER_QOS)
    node.create_subscription(Float64MultiArray, 'in', lambda _: None, STREAM_QOS)
    assert handlers(node) == 0
    # Handlers an endpoint asks for are still made.
    node.create_publisher(Float64MultiArray, 'watched', STREAM_PUBLISHER_QOS,
                          event_callbacks=PublisherEventCallbacks(matched=lambda _: None))
    assert handlers(node) == 3  # matched, and the defaults an explicit set keeps
    node.create_subscription(Float64MultiArray, 'watched', lambda _: None, STREAM_QOS,
                             event_callbacks=SubscriptionEventCallbacks(matched=lambda _: None))
    assert handlers(node) == 6


def unmatched_after_two_checks(ros, node):
    """Run the diagnostics' check twice, discovery given its time; return what was refused."""
    check = Unmatched(node)
    check.check(node.refusals)
    ros.spin_for(0.3)
    check.check(node.refusals)
    return node.refusals.last


def test_a_publisher_the_subscription_cannot_match_is_a_refused_input(ros):
    # What rclpy's default handlers would have logged: said on /diagnostics, naming the topic.
    node = ros.make(functools.partial(SkinNode, 'subject'))
    node.create_subscription(Float64MultiArray, 'in', lambda _: None, STREAM_QOS)  # reliable
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    ros.helper.create_publisher(Float64MultiArray, 'in', best_effort)
    assert ros.spin_until(lambda: node.count_publishers('/in') == 1, 5.0)
    said = unmatched_after_two_checks(ros, node)
    assert said.startswith('/in refused: 1 publisher(s) not matched: an incompatible QoS or '
                           'message type (this subscription takes Float64MultiArray, reliable')


def test_a_publisher_of_another_type_is_a_refused_input_and_a_matched_one_is_not(ros):
    node = ros.make(functools.partial(SkinNode, 'subject'))
    subscription = node.create_subscription(Float64MultiArray, 'in', lambda _: None,
                                            STREAM_QOS)
    ros.helper.create_publisher(Float64MultiArray, 'in', STREAM_PUBLISHER_QOS)
    assert ros.spin_until(lambda: subscription.get_publisher_count() == 1, 5.0)
    assert unmatched_after_two_checks(ros, node) == ''
    # Another participant: Fast DDS makes no second type of a topic in one.
    other = ContextNode('other', domain_id=ros.context.get_domain_id())
    try:
        other.node.create_publisher(String, 'in', 10)
        assert ros.spin_until(lambda: node.count_publishers('/in') == 2, 10.0)
        assert '/in refused: 1 publisher(s) not matched' in unmatched_after_two_checks(ros, node)
    finally:
        other.close()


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


class IdleNode(SkinNode):
    GATE_CLOCK_WHILE_IDLE = True


def clock_at(seconds: float) -> Clock:
    msg = Clock()
    msg.clock.sec = int(seconds)
    msg.clock.nanosec = int(round((seconds % 1.0) * 1e9))
    return msg


def test_an_idle_node_on_sim_time_takes_clock_only_when_it_reads_the_time(ros):
    # The simulator publishes /clock every cycle (100 Hz): each would wake an idle learner or a
    # disabled controller (7-9 % of a core measured before, bench_idle.py's sim_time rows).
    node = ros.make(functools.partial(IdleNode, 'subject'), {'use_sim_time': True})
    SampleTime(node)  # the other /clock subscription a node may make
    clocks = [s for s in node.subscriptions if s.topic_name == CLOCK]
    assert len(clocks) == 2
    assert all(s.callback_group is node.idle_gate for s in clocks)
    assert not node.idle_gate.is_open
    witness: list[Clock] = []
    ros.helper.create_subscription(Clock, CLOCK, witness.append, 10)
    publisher = ros.helper.create_publisher(Clock, CLOCK, 10)
    assert ros.spin_until(lambda: publisher.get_subscription_count() == 3, 5.0)
    publisher.publish(clock_at(5.0))
    assert ros.spin_until(lambda: len(witness) == 1, 5.0)
    ros.spin_for(0.1)
    assert node.get_clock().now().nanoseconds == 0  # nothing woke the node for it
    # Read while idle (readiness, /diagnostics), the clock is brought up to the newest /clock.
    assert ros.spin_until(lambda: (node.refresh_clock(),
                                   node.get_clock().now().nanoseconds)[1] == 5_000_000_000, 5.0)
    # Working, the node follows every /clock as rclpy's would.
    node.idle_gate.is_open = True
    node.wake.trigger()
    publisher.publish(clock_at(6.5))
    assert ros.spin_until(lambda: node.get_clock().now().nanoseconds == 6_500_000_000, 5.0)


def test_an_idle_node_taken_off_sim_time_reads_the_system_clock(ros):
    node = ros.make(functools.partial(IdleNode, 'subject'), {'use_sim_time': True})
    assert node.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
    node.refresh_clock()  # its /clock subscription is gone: nothing to take, no error
    assert node.get_clock().now().nanoseconds > 0


def test_a_node_that_does_not_ask_keeps_rclpys_clock(ros):
    node = ros.make(functools.partial(SkinNode, 'subject'), {'use_sim_time': True})
    clocks = [s for s in node.subscriptions if s.topic_name == CLOCK]
    assert len(clocks) == 1 and clocks[0].callback_group is not node.idle_gate
    publisher = ros.helper.create_publisher(Clock, CLOCK, 10)
    assert ros.spin_until(lambda: publisher.get_subscription_count() == 1, 5.0)
    publisher.publish(clock_at(2.0))
    assert ros.spin_until(lambda: node.get_clock().now().nanoseconds == 2_000_000_000, 5.0)
