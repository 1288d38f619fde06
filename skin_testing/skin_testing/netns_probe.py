"""
``python -m skin_testing.netns_probe TOPIC``: count a Float64MultiArray stream from another host.

A probe for a namespace host (skin_testing.netns), where the test process's own probe cannot
see: it subscribes to TOPIC (reliable, depth 10) and prints one line every 0.25 s, the wall time
and the messages received so far, until SIGTERM or SIGINT.
"""

from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray

PERIOD = 0.25  # s


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print('usage: python -m skin_testing.netns_probe TOPIC', file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node('netns_probe')
    received = [0]

    def count(message: Float64MultiArray) -> None:
        received[0] += 1

    node.create_subscription(Float64MultiArray, args[0], count, 10)
    stopping = [False]

    def stop(signum: int, frame: object) -> None:
        stopping[0] = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    next_line = time.monotonic() + PERIOD
    try:
        while not stopping[0]:
            rclpy.spin_once(node, timeout_sec=max(next_line - time.monotonic(), 0.0))
            if time.monotonic() >= next_line:
                print(f'{time.time():.3f} {received[0]}', flush=True)
                next_line += PERIOD
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
