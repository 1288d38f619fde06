"""ContextNode: its own context, waits with one spin timeout, and a clean shutdown."""

from __future__ import annotations

import os
import time

import pytest
from std_msgs.msg import String

from skin_ros.context import ContextNode, SPIN_TIMEOUT
from skin_testing.graph import next_domain_id
from skin_testing.workspace import PROFILE


@pytest.fixture
def owner():
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    owner = ContextNode('context_test', namespace='/skin', domain_id=next_domain_id())
    yield owner
    owner.close()


def test_spin_until_takes_messages_and_always_spins_with_the_same_timeout(owner, monkeypatch):
    timeouts = []
    spin_once = owner.executor.spin_once

    def recorded(timeout_sec=None):
        timeouts.append(timeout_sec)
        spin_once(timeout_sec=timeout_sec)

    monkeypatch.setattr(owner.executor, 'spin_once', recorded)
    received = []
    owner.node.create_subscription(String, 'chatter', received.append, 10)
    publisher = owner.node.create_publisher(String, 'chatter', 10)
    assert owner.node.get_namespace() == '/skin' and owner.context.ok()
    assert owner.spin_until(lambda: publisher.get_subscription_count() > 0, 10.0)
    publisher.publish(String(data='hello'))
    assert owner.spin_until(lambda: bool(received), 10.0)
    assert received[0].data == 'hello'
    owner.spin_for(0.05)
    # One timeout on every call: rclpy restarts its ready-callback iterator when it changes.
    assert timeouts and set(timeouts) == {SPIN_TIMEOUT}


def test_spin_until_says_false_once_the_timeout_has_passed(owner):
    started = time.monotonic()
    assert owner.spin_until(lambda: False, 0.2) is False
    assert 0.2 <= time.monotonic() - started < 0.2 + 1.0
    assert owner.spin_until(lambda: True, 0.0) is True  # a condition that holds needs no spin


def test_spin_for_lasts_its_duration():
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    owner = ContextNode('context_test', domain_id=next_domain_id())
    try:
        started = time.monotonic()
        owner.spin_for(0.3)
        assert 0.3 <= time.monotonic() - started < 0.3 + 1.0
    finally:
        owner.close()
    assert not owner.context.ok()
