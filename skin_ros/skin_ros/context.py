"""A node on an rclpy Context of its own, spun by its owner's thread with one spin timeout."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import time
from typing import Any

import rclpy
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

#: spin_once's timeout (s), the same on every call: rclpy (7.1) starts its ready-callback
#: iterator afresh whenever spin_once's arguments change, and a fresh one only ever resumes
#: pending coroutines (a waiting service call or action) and never reaches new messages.
SPIN_TIMEOUT = 0.01


class ContextNode:
    """
    One node with its own Context and SingleThreadedExecutor, for a process that is no node.

    The session command's client and the tests' probes and fixtures are such owners: they wait
    on the graph with ``spin_until`` from their one thread, and ``close`` shuts the context
    down. Signals stay the process's own (no rclpy handlers are installed).
    """

    def __init__(self, name: str, *, namespace: str | None = None, domain_id: int | None = None,
                 parameter_overrides: Sequence[Parameter] | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(
            name, namespace=namespace, context=self.context,
            parameter_overrides=list(parameter_overrides or []))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[Any, str], Client] = {}

    def client(self, srv_type: Any, name: str) -> Client:
        """
        Return this node's client of service ``name``, made on its first use and kept.

        A client made for each call is a new response reader each time, which the server must
        discover before it can answer (skin_ros.calls): one per service makes that once.
        """
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def spin_once(self) -> None:
        """Run the callbacks ready now, or wait SPIN_TIMEOUT at most for one."""
        self.executor.spin_once(timeout_sec=SPIN_TIMEOUT)

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``condition()`` holds; False when ``timeout`` s pass first."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() >= deadline:
                return False
            self.spin_once()
        return True

    def spin_for(self, duration: float) -> None:
        """Process callbacks for ``duration`` s (to collect a stream, not to await readiness)."""
        self.spin_until(lambda: False, duration)

    def close(self) -> None:
        """Stop the executor, destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
