"""
``python -m skin_testing.netns_probe``: a probe on a namespace host, where the test's cannot see.

Modes, all on Float64MultiArray topics, until SIGTERM or SIGINT:

``count TOPIC``
    every 0.25 s a line: the wall time and the messages received so far;
``record TOPIC...``
    a line per message: the topic, the wall time it arrived, its values;
``publish TOPIC RATE V1,V2,...``
    publish the values at RATE Hz (as a controller commands a segment), a line per message;
``control ROBOT SEGMENT CONTROLLER RADIUS LENGTH STIFFNESS KAPPA_X``
    what a base host gives a controller, without a learner or a reference node: the segment's
    model (latched; m, m, N m^2) and a constant curvature reference (1/m, 50 Hz). It prints a
    line per change of the controller's /diagnostics (``status TIME LEVEL ENABLED MESSAGE``) and
    of the driver's liveliness on actuation/owner (``owner TIME ALIVE``), and takes ``enable``
    and ``disable`` on stdin (``enable TIME true|false MESSAGE``).
``loop COMMAND_TOPIC ERROR_TOPIC``
    the control loop's latency where this probe runs: per controller error (Vector3Stamped,
    stamped with the driver's sample), a line ``loop LATENCY``, s from that sample to the
    arrival here of the last command before the error (the controller publishes its command,
    then the error of the same sample).

Subscriptions are reliable with depth 10, the publisher the driver's command QoS.
"""

from __future__ import annotations

from collections.abc import Callable
import math
import queue
import signal
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.event_handler import QoSLivelinessChangedInfo, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool

from skin_interfaces.msg import SegmentModel
from skin_ros.diagnostics import status_values
from skin_ros.names import CONTROLLER_ENABLE, DIAGNOSTICS, RobotNames, status_name
from skin_ros.qos import COMMAND_PUBLISHER_QOS, DIAGNOSTICS_QOS, LATCHED_QOS, OWNER_QOS

PERIOD = 0.25  # s, of the count lines

USAGE = ('usage: python -m skin_testing.netns_probe count TOPIC | record TOPIC... | '
         'publish TOPIC RATE V1,V2,... | '
         'control ROBOT SEGMENT CONTROLLER RADIUS LENGTH STIFFNESS KAPPA_X | '
         'loop COMMAND_TOPIC ERROR_TOPIC')
REFERENCE_RATE = 50.0  # Hz, of the control mode's reference


class Control:
    """The control mode: model and reference for one controller, its status and the owner's."""

    def __init__(self, node: Node, args: list[str]) -> None:
        robot, segment, controller = args[:3]
        radius, length, stiffness, kappa = (float(a) for a in args[3:7])
        names = RobotNames(robot).segment(segment)
        self.node = node
        self.status = status_name(controller, f'{robot}/{segment}')
        self.model = node.create_publisher(SegmentModel, names.model, LATCHED_QOS)
        self.model.publish(SegmentModel(radius=radius, length=length,
                                        rest_lengths=[length] * 4,
                                        bending_stiffness=stiffness))
        self.reference = node.create_publisher(Vector3Stamped, names.curvature_reference,
                                               COMMAND_PUBLISHER_QOS)
        self.kappa = kappa
        self.frame = f'{robot}/{segment}/base'
        self.enable = node.create_client(SetBool, names.controller(CONTROLLER_ENABLE,
                                                                   controller))
        self._said: tuple[str, ...] = ()
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)
        node.create_subscription(
            String, names.owner, lambda m: None, OWNER_QOS,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self.requests: queue.SimpleQueue[str] = queue.SimpleQueue()
        threading.Thread(target=self._read, daemon=True).start()
        node.create_timer(1.0 / REFERENCE_RATE, self._tick)

    def _read(self) -> None:
        for line in sys.stdin:
            self.requests.put(line.strip())

    def _tick(self) -> None:
        msg = Vector3Stamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.frame
        msg.vector.x = self.kappa
        self.reference.publish(msg)
        while not self.requests.empty():
            request = self.requests.get()
            if request in ('enable', 'disable') and self.enable.service_is_ready():
                future = self.enable.call_async(SetBool.Request(data=request == 'enable'))
                future.add_done_callback(self._answered)
            elif request in ('enable', 'disable'):
                print(f'{request} {time.time():.4f} false the service is not reachable',
                      flush=True)

    @staticmethod
    def _answered(future: Any) -> None:
        answer = future.result()
        print(f'enable {time.time():.4f} {str(answer.success).lower()} {answer.message}',
              flush=True)

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        for status in array.status:
            if status.name != self.status:
                continue
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            said = (str(level), status_values(status).get('enabled', '?'), status.message)
            if said != self._said:
                self._said = said
                print(f'status {time.time():.4f} {" ".join(said)}', flush=True)

    @staticmethod
    def _on_liveliness(info: QoSLivelinessChangedInfo) -> None:
        print(f'owner {time.time():.4f} {info.alive_count}', flush=True)


def _recorder(topic: str) -> Callable[[Float64MultiArray], None]:
    def record(message: Float64MultiArray) -> None:
        values = ' '.join(f'{v:.3f}' for v in message.data)
        print(f'{topic} {time.time():.4f} {values}', flush=True)
    return record


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    arity = {'count': 2, 'publish': 4, 'control': 8, 'loop': 3}
    if len(args) < 2 or args[0] not in ('count', 'record', *arity) or (
            args[0] in arity and len(args) != arity[args[0]]):
        print(USAGE, file=sys.stderr)
        return 2
    mode = args[0]
    rclpy.init()
    node = rclpy.create_node('netns_probe')
    received = [0]
    period = PERIOD
    publisher = None
    values: list[float] = []
    if mode == 'count':
        def count(message: Float64MultiArray) -> None:
            received[0] += 1
        node.create_subscription(Float64MultiArray, args[1], count, 10)
    elif mode == 'control':
        Control(node, args[1:])
        period = 3600.0
    elif mode == 'loop':
        last_command = [math.nan]

        def on_command(message: Float64MultiArray) -> None:
            last_command[0] = time.time()

        def on_error(message: Vector3Stamped) -> None:
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            print(f'loop {last_command[0] - stamp:.6f}', flush=True)

        node.create_subscription(Float64MultiArray, args[1], on_command, 10)
        node.create_subscription(Vector3Stamped, args[2], on_error, 10)
        period = 3600.0
    elif mode == 'record':
        for topic in args[1:]:
            node.create_subscription(Float64MultiArray, topic, _recorder(topic), 10)
        period = 3600.0
    else:
        publisher = node.create_publisher(Float64MultiArray, args[1], COMMAND_PUBLISHER_QOS)
        period = 1.0 / float(args[2])
        values = [float(v) for v in args[3].split(',')]
    stopping = [False]

    def stop(signum: int, frame: object) -> None:
        stopping[0] = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    next_tick = time.monotonic() + period
    try:
        while not stopping[0]:
            rclpy.spin_once(node, timeout_sec=min(max(next_tick - time.monotonic(), 0.0), 0.1))
            if time.monotonic() >= next_tick:
                next_tick += period
                if mode == 'count':
                    print(f'{time.time():.3f} {received[0]}', flush=True)
                elif publisher is not None:
                    publisher.publish(Float64MultiArray(data=values))
                    print(f'{time.time():.4f}', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
