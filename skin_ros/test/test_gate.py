"""Gate: a closed group's subscription wakes nobody; its samples wait to be taken, in order."""

from __future__ import annotations

import os

import pytest
from std_msgs.msg import String

from skin_ros.context import ContextNode
from skin_ros.gate import Gate, take_queued
from skin_ros.qos import STREAM_QOS
from skin_testing.graph import next_domain_id
from skin_testing.workspace import PROFILE


@pytest.fixture
def owner():
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    owner = ContextNode('gate_test', domain_id=next_domain_id())
    yield owner
    owner.close()


def test_a_closed_gate_keeps_its_samples_until_they_are_taken(owner):
    node = owner.node
    gate = Gate()
    called = []
    subscription = node.create_subscription(String, 'stream', called.append, STREAM_QOS,
                                            callback_group=gate)
    # A second subscription outside the gate: the executor spins, and takes its samples.
    seen = []
    node.create_subscription(String, 'stream', seen.append, STREAM_QOS)
    publisher = node.create_publisher(String, 'stream', 100)  # keeps the burst for both readers
    assert owner.spin_until(lambda: publisher.get_subscription_count() == 2, 10.0)
    for i in range(15):
        publisher.publish(String(data=str(i)))
    assert owner.spin_until(lambda: bool(seen) and seen[-1].data == '14', 10.0)
    owner.spin_for(0.2)
    assert called == []  # the executor never ran the gated callback
    # The newest samples, as deep as the QoS keeps them, oldest first, each with its info.
    taken = list(take_queued(subscription))
    assert [msg.data for msg, _ in taken] == [str(i) for i in range(15 - STREAM_QOS.depth, 15)]
    assert all(info['source_timestamp'] > 0 for _, info in taken)
    assert list(take_queued(subscription)) == []
    # Open, it is a plain group.
    gate.is_open = True
    publisher.publish(String(data='open'))
    assert owner.spin_until(lambda: [m.data for m in called] == ['open'], 10.0)
