"""Tier-2 helpers: nodes in this process on a fresh rclpy Context and a private DDS domain."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
import gc
import os
import threading
import time
from typing import Any, TypeVar

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from std_msgs.msg import Float64MultiArray, String

from skin_interfaces.srv import ClaimActuation
from skin_ros.context import ContextNode
from skin_ros.names import SegmentNames
from skin_ros.qos import OWNER_QOS
from skin_testing.graph import next_domain_id
from skin_testing.workspace import PROFILE

N = TypeVar('N', bound=Node)


class Ros(ContextNode):
    """A fresh Context with one executor; nodes added to it spin together with its helper."""

    def __init__(self) -> None:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        super().__init__('tier2_helper', domain_id=next_domain_id())
        self.helper = self.node
        self.nodes: list[Node] = []  # added besides the helper

    def add(self, node: N) -> N:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def make(self, cls: Callable[..., N], params: dict[str, Any] | None = None,
             **kwargs: Any) -> N:
        overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
        try:
            node = cls(context=self.context, parameter_overrides=overrides, **kwargs)
        except BaseException:
            # A node refused in its constructor is half built: its rcl node, and with it the
            # /rosout publisher rcl registers process-wide by logger name, lives on until the
            # garbage collector frees it, and until then a later node of the same name logs
            # nothing to /rosout. Free it now, not at some later collection.
            gc.collect()
            raise
        return self.add(node)

    def close(self) -> None:
        for node in reversed(self.nodes):
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                shutdown()
            self.executor.remove_node(node)
            node.destroy_node()
        super().close()


def open_ros() -> Iterator[Ros]:
    """Fixture body: test modules bind it with ``ros = pytest.fixture(open_ros, name='ros')``."""
    ros = Ros()
    try:
        yield ros
    finally:
        ros.close()


def set_parameter(node: Node, name: str, value: Any) -> Any:
    """Set one parameter; return the SetParametersResult."""
    return node.set_parameters([Parameter(name, value=value)])[0]


class Heartbeat:
    """
    Assert a publisher's liveliness every 50 ms from a thread of its own (skin_ros.qos.OWNER_QOS).

    The driver asserts it from its executor, which nothing else blocks; a tier-2 test's one
    executor stops whenever the test does something else, which a loaded machine can stretch past
    the lease. The thread ends with the publisher.
    """

    def __init__(self, publisher: Publisher) -> None:
        self._publisher = publisher
        self._stop = threading.Event()
        threading.Thread(target=self._beat, name='heartbeat', daemon=True).start()

    def _beat(self) -> None:
        while not self._stop.wait(0.05):
            try:
                self._publisher.assert_liveliness()
            except Exception:  # the publisher was destroyed with its node: the test is over
                return

    def stop(self) -> None:
        self._stop.set()


#: The packaged default experiment's segment.
DEFAULT_SEGMENT = SegmentNames('skin', 'seg0')


class StandInDriver:
    """
    The driver's side of a segment's actuators, for tier-2 tests of nodes that command them.

    It arbitrates as skin_driver does (``actuation/claim`` grants when nobody or the claimant
    holds the segment, refuses naming the owner otherwise, releases only for the owner, answers
    word for word as skin_driver.safety does), is the only writer of the latched
    ``actuation/owner``, and records every ``pressure/command`` with its arrival time.
    """

    def __init__(self, ros: Ros, segment: SegmentNames = DEFAULT_SEGMENT,
                 claims: bool = True) -> None:
        node = ros.helper
        self.holder = ''
        self.claims: list[tuple[str, bool]] = []
        self.commands: list[tuple[float, list[float]]] = []  # (monotonic s, Pa)
        #: When the commander published each command (DDS source timestamp, wall s): a command
        #: sent before some event may arrive after it on a loaded machine.
        self.sent: list[float] = []
        self.command = [0.0] * 4  # the latest, Pa
        self._owner_pub = node.create_publisher(String, segment.owner, OWNER_QOS)
        if claims:  # False: a driver that does not arbitrate (its claim service is absent)
            node.create_service(ClaimActuation, segment.claim, self._on_claim)
        # rclpy's annotation leaves out the (message, info) callback it also takes.
        node.create_subscription(Float64MultiArray, segment.pressure_command,
                                 self._on_command, 100)  # type: ignore[arg-type]
        self.heartbeat = Heartbeat(self._owner_pub)  # the driver's sign of life
        self.give_to('')

    def _on_command(self, msg: Float64MultiArray, info: Mapping[str, int]) -> None:
        self.command = list(msg.data)
        self.commands.append((time.monotonic(), list(msg.data)))
        self.sent.append(info['source_timestamp'] * 1e-9)

    def give_to(self, holder: str) -> None:
        """Grant the actuators to ``holder`` ('' takes them back): vent, publish the owner."""
        self.holder = holder
        self.command = [0.0] * 4
        self._owner_pub.publish(String(data=holder))

    def _on_claim(self, request: Any, response: Any) -> Any:
        self.claims.append((request.claimant, request.claim))
        if request.claim and self.holder == request.claimant:
            response.success, response.message = True, 'already held'
        elif request.claim and not self.holder:
            response.success, response.message = True, 'granted'
            self.give_to(request.claimant)
        elif request.claim:
            response.success, response.message = False, f'held by {self.holder}'
        elif self.holder == request.claimant:
            response.success, response.message = True, 'released'
            self.give_to('')
        else:
            response.success = False
            response.message = (f'{request.claimant} does not hold it '
                                f'(owner: {self.holder or "nobody"})')
        response.owner = self.holder
        return response
