"""
``python -m skin_testing.netns_probe``: a probe on a namespace host, where the test's cannot see.

Modes, all on Float64MultiArray topics, until SIGTERM or SIGINT:

``count TOPIC``
    every 0.25 s a line: the wall time and the messages received so far;
``record TOPIC...``
    a line per message: the topic, the wall time it arrived, its values;
``publish TOPIC RATE V1,V2,...``
    publish the values at RATE Hz (as a controller commands a segment), a line per message.

Subscriptions are reliable with depth 10, the publisher the driver's command QoS.
"""

from __future__ import annotations

from collections.abc import Callable
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray

from skin_ros.qos import COMMAND_PUBLISHER_QOS

PERIOD = 0.25  # s, of the count lines

USAGE = ('usage: python -m skin_testing.netns_probe count TOPIC | record TOPIC... | '
         'publish TOPIC RATE V1,V2,...')


def _recorder(topic: str) -> Callable[[Float64MultiArray], None]:
    def record(message: Float64MultiArray) -> None:
        values = ' '.join(f'{v:.3f}' for v in message.data)
        print(f'{topic} {time.time():.4f} {values}', flush=True)
    return record


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2 or args[0] not in ('count', 'record', 'publish') or (
            args[0] == 'count' and len(args) != 2) or (args[0] == 'publish' and len(args) != 4):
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
