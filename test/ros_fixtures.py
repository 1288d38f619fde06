"""Tier-2 helpers: nodes in this process on a fresh rclpy Context and a private DDS domain."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import os
import time

from graph_harness import next_domain_id, PROFILE
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter


class Ros:
    """A fresh Context with one executor; nodes added to it spin together."""

    def __init__(self) -> None:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=next_domain_id())
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list = []
        self.helper = self.add(rclpy.create_node('tier2_helper', context=self.context))

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def make(self, cls, params: dict | None = None, **kwargs):
        overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
        return self.add(cls(context=self.context, parameter_overrides=overrides, **kwargs))

    def spin_for(self, duration: float) -> None:
        # Always the same timeout: rclpy 7.1 restarts its ready-callback generator whenever
        # spin_once's arguments change, and a restarted one only ever resumes pending
        # coroutines (a waiting service or action) and never reaches new messages.
        deadline = time.monotonic() + duration
        while deadline - time.monotonic() > 0.0:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def close(self) -> None:
        for node in reversed(self.nodes):
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                shutdown()
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


def open_ros() -> Iterator[Ros]:
    """Fixture body: test modules bind it with ``ros = pytest.fixture(open_ros, name='ros')``."""
    ros = Ros()
    try:
        yield ros
    finally:
        ros.close()


def set_parameter(node, name, value):
    """Set one parameter; return the SetParametersResult."""
    return node.set_parameters([Parameter(name, value=value)])[0]
