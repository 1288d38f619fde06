"""The session's rclpy side: one client node that watches the graph and calls its services."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
import math
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.client import Client
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, String

from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_ros.calls import ResentCall
from skin_ros.context import ContextNode
from skin_ros.diagnostics import status_values
from skin_ros.names import DIAGNOSTICS, RobotNames
from skin_ros.qos import DIAGNOSTICS_QOS, LATCHED_QOS, STREAM_QOS


class SessionError(Exception):
    """The session cannot go on; the message says why (a node died, a timeout, a refusal)."""


class SessionTimeoutError(SessionError):
    """A wait ran out of time (and nothing else went wrong meanwhile: a node's death is not it)."""


class StopRequestedError(Exception):
    """SIGINT or SIGTERM: the user stopped the session."""


@dataclass
class SegmentWatch:
    """What the client has seen of one segment."""

    first_curvature: float | None = None  # time.monotonic() of the first curvature
    geometry: Any = None  # the latest SegmentGeometry
    model: Any = None  # the latest SegmentModel
    applied: tuple[float, ...] = ()  # the latest pressure/applied, Pa
    peak_applied: float = 0.0  # Pa, the most the driver sent this segment
    owner: str | None = None  # who holds the actuators, as the driver says ('' = nobody)


@dataclass
class Watch:
    """Everything the client has seen, updated by its callbacks."""

    segments: dict[str, SegmentWatch] = field(default_factory=dict)
    statuses: dict[str, DiagnosticStatus] = field(default_factory=dict)  # by status name
    received: dict[str, float] = field(default_factory=dict)  # time.monotonic() of the latest

    def status(self, name: str) -> DiagnosticStatus | None:
        return self.statuses.get(name)

    def values(self, name: str) -> dict[str, str]:
        status = self.statuses.get(name)
        return status_values(status) if status is not None else {}


class SessionClient:
    """
    The session's node on a context of its own, spun only from the main thread.

    Every wait goes through ``spin_until``, which also watches the stop flag (Ctrl-C) and the
    ``check`` the session gives it (its node processes still alive), so no wait outlives a dead
    node or a user who asked to stop.
    """

    def __init__(self, robot: str, segments: Iterable[str], stop: threading.Event,
                 check: Callable[[], None], use_sim_time: bool = False) -> None:
        self.robot = robot
        self.stop = stop
        self.check = check
        # On the nodes' clock: the phases it marks are in the stamps' time, the bag's.
        self.context_node = ContextNode(
            'session', namespace=RobotNames(robot).namespace,
            parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)])
        self.watch = Watch()
        self._actions: dict[tuple[Any, str], ActionClient] = {}
        # Only until each segment's first estimate (curvature_seen): a 100 Hz stream the session
        # does not read costs it a wake-up per sample, on the cores the control loops share.
        self._curvature: list[Subscription] = []
        for name in segments:
            seen = SegmentWatch()
            self.watch.segments[name] = seen
            names = RobotNames(robot).segment(name)
            self._curvature.append(self.node.create_subscription(
                Vector3Stamped, names.curvature, self._on_curvature(seen), STREAM_QOS))
            self.node.create_subscription(Float64MultiArray, names.pressure_applied,
                                          self._on_applied(seen), STREAM_QOS)
            self.node.create_subscription(SegmentGeometry, names.geometry,
                                          self._on_geometry(seen), LATCHED_QOS)
            self.node.create_subscription(SegmentModel, names.model, self._on_model(seen),
                                          LATCHED_QOS)
            self.node.create_subscription(String, names.owner, self._on_owner(seen),
                                          LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                      DIAGNOSTICS_QOS)

    @property
    def node(self) -> Node:
        return self.context_node.node

    @property
    def executor(self) -> SingleThreadedExecutor:
        return self.context_node.executor

    # --- callbacks --------------------------------------------------------------------------
    @staticmethod
    def _on_curvature(seen: SegmentWatch) -> Callable[[Vector3Stamped], None]:
        def callback(_msg: Vector3Stamped) -> None:
            if seen.first_curvature is None:
                seen.first_curvature = time.monotonic()
        return callback

    @staticmethod
    def _on_applied(seen: SegmentWatch) -> Callable[[Float64MultiArray], None]:
        def callback(msg: Float64MultiArray) -> None:
            seen.applied = tuple(msg.data)
            seen.peak_applied = max(seen.peak_applied, *seen.applied, 0.0)
        return callback

    @staticmethod
    def _on_geometry(seen: SegmentWatch) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            seen.geometry = msg
        return callback

    @staticmethod
    def _on_model(seen: SegmentWatch) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            seen.model = msg
        return callback

    @staticmethod
    def _on_owner(seen: SegmentWatch) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            seen.owner = str(msg.data)
        return callback

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            self.watch.statuses[status.name] = status
            self.watch.received[status.name] = now

    def curvature_seen(self) -> None:
        """Stop taking curvature: every segment's first estimate is in (first_curvature)."""
        for subscription in self._curvature:
            self.node.destroy_subscription(subscription)
        self._curvature.clear()

    # --- waiting ----------------------------------------------------------------------------
    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str,
                   tick: Callable[[], None] | None = None) -> None:
        """Spin until ``condition()``; SessionError naming ``what`` after ``timeout`` s."""
        def done() -> bool:
            if condition():
                return True
            if self.stop.is_set():
                raise StopRequestedError()
            self.check()
            if tick is not None:
                tick()
            return False

        if not self.context_node.spin_until(done, timeout):
            raise SessionTimeoutError(f'{what}: not within {timeout:g} s')

    def spin_once(self) -> None:
        self.context_node.spin_once()

    def wait_future(self, future: Future, timeout: float, what: str,
                    tick: Callable[[], None] | None = None) -> Any:
        self.spin_until(future.done, timeout, what, tick)
        return future.result()

    def service(self, srv_type: Any, name: str) -> Client:
        """Return the session's one client of ``name`` (skin_ros.context.ContextNode.client)."""
        return self.context_node.client(srv_type, name)

    def call(self, client: Client, request: Any, timeout: float, what: str,
             idempotent: bool = False) -> Any:
        """
        Call a service (waiting for it first); SessionError when it does not answer.

        An ``idempotent`` request is resent while unanswered (skin_ros.calls).
        """
        self.spin_until(client.service_is_ready, timeout, f'{what}: service {client.srv_name}')
        if not idempotent:
            return self.wait_future(client.call_async(request), timeout, what)
        call = ResentCall(self.node, client, request)
        try:
            return self.wait_future(call.future, timeout, what)
        finally:
            call.close()

    def call_quietly(self, client: Client, request: Any, timeout: float) -> Any | None:
        """
        Call an idempotent service during shutdown (estop, disable); None when it fails.

        No stop flag and no process checks: the session is stopping already.
        """
        deadline = time.monotonic() + timeout
        if not self.context_node.spin_until(client.service_is_ready, timeout):
            return None
        call = ResentCall(self.node, client, request)
        try:
            if not self.context_node.spin_until(call.done, deadline - time.monotonic()):
                return None
        finally:
            call.close()
        return call.result()

    def action(self, action_type: Any, name: str) -> ActionClient:
        """Return the session's one client of action ``name``, made on its first use."""
        key = (action_type, name)
        if key not in self._actions:
            self._actions[key] = ActionClient(self.node, action_type, name)
        return self._actions[key]

    def send_goal(self, client: ActionClient, goal: Any, timeout: float, what: str,
                  feedback: Callable[[Any], None],
                  refused: Callable[[float], str] | None = None) -> ClientGoalHandle:
        """
        Send ``goal``; SessionError when it is refused, with ``refused(sent)``'s reason.

        ``sent`` is the time.monotonic() of the goal: the reason must be newer than it.
        """
        self.spin_until(client.server_is_ready, timeout, f'{what}: action server')
        sent = time.monotonic()
        handle: ClientGoalHandle = self.wait_future(
            client.send_goal_async(goal, feedback_callback=feedback), timeout, what)
        if not handle.accepted:
            reason = refused(sent) if refused is not None else ''
            raise SessionError(f'{what}: goal refused' + (f': {reason}' if reason else ''))
        return handle

    def said_since(self, name: str, key: str, since: float, timeout: float) -> str:
        """
        Return ``key`` of status ``name`` from a report newer than ``since``; '' after timeout.

        For a reason a node gives on /diagnostics (1 Hz) and nowhere else.
        """
        watch = self.watch
        try:
            self.spin_until(lambda: watch.received.get(name, -math.inf) > since
                            and bool(watch.values(name).get(key)), timeout, f'{name} {key}')
        except SessionTimeoutError:
            return ''
        return watch.values(name).get(key, '')

    def now(self) -> float:
        """Return the ROS time, s (the stamps of the bag's samples)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def close(self) -> None:
        self.context_node.close()
