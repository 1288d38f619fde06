"""
A user's client written against docs/design.md §3-4: it imports no project module but the names.

Run as its own process against a running driver, estimator and learner. It calls learn_geometry,
subscribes to curvature, runs learn_stiffness with the default goal and prints one JSON line of
what it saw. Usage: python -m skin_testing.design_client [/robot/segment] [timeout_s]
"""

from __future__ import annotations

from collections.abc import Callable
import json
import math
import sys
import time
from typing import Any

from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.action import ActionClient

from skin_interfaces.action import LearnStiffness
from skin_interfaces.srv import LearnGeometry
from skin_ros.names import CURVATURE, LEARN_GEOMETRY, LEARN_STIFFNESS, SegmentNames


def main() -> int:
    namespace = sys.argv[1] if len(sys.argv) > 1 else SegmentNames('skin', 'seg0').namespace
    timeout = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    rclpy.init()
    # In the segment's namespace: the segment's names, relative, resolve in it.
    node = rclpy.create_node('design_client', namespace=namespace)
    deadline = time.monotonic() + timeout
    report: dict[str, Any] = {}

    def spin_until(done: Callable[[], bool]) -> None:
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError('timed out')
            rclpy.spin_once(node, timeout_sec=0.05)

    curvatures: list[Any] = []
    node.create_subscription(Vector3Stamped, CURVATURE, curvatures.append, 10)
    geometry = node.create_client(LearnGeometry, LEARN_GEOMETRY)
    spin_until(geometry.service_is_ready)
    future = geometry.call_async(LearnGeometry.Request(duration=0.0))
    spin_until(future.done)
    response = future.result()
    report['geometry'] = {'success': response.success, 'message': response.message,
                          'radius': response.radius, 'length': response.length,
                          'rest_lengths': list(response.rest_lengths)}

    action = ActionClient(node, LearnStiffness, LEARN_STIFFNESS)
    spin_until(action.server_is_ready)
    spin_until(lambda: len(curvatures) > 0)
    feedback: list[Any] = []
    # A learner that has not yet seen fresh readings refuses a goal (it says why on
    # /diagnostics); a client simply asks again a little later.
    attempts = 0
    while True:
        attempts += 1
        goal_future = action.send_goal_async(
            LearnStiffness.Goal(), feedback_callback=lambda f: feedback.append(f.feedback))
        spin_until(goal_future.done)
        handle = goal_future.result()
        if handle.accepted or attempts == 5:
            break
        retry_at = time.monotonic() + 1.0
        spin_until(lambda: time.monotonic() > retry_at)  # noqa: B023 (called here, at once)
    report['attempts'] = attempts
    report['accepted'] = handle.accepted
    started = time.monotonic()
    if handle.accepted:
        result_future = handle.get_result_async()
        spin_until(result_future.done)
        result = result_future.result().result
        report['result'] = {
            'success': result.success, 'message': result.message,
            'bending_stiffness': result.bending_stiffness,
            'bending_stiffness_std': result.bending_stiffness_std,
            'ci95': result.ci95, 'samples': list(result.samples),
            'elastic_modulus': result.elastic_modulus,
        }
        report['learn_seconds'] = time.monotonic() - started
    report['feedback_steps'] = [f.step for f in feedback]
    report['curvature_messages'] = len(curvatures)
    report['curvature_frame'] = curvatures[-1].header.frame_id if curvatures else ''
    report['curvature_finite'] = all(math.isfinite(c.vector.x) and math.isfinite(c.vector.y)
                                     for c in curvatures)
    print(json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
