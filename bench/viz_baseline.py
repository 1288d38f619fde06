"""Baseline of the viz benchmark: an idle rclpy node with viz's inputs and outputs, prebuilt."""

import signal
import sys
import threading

from geometry_msgs.msg import Point, PoseStamped, Vector3Stamped
import rclpy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

# The names only (pure Python): the baseline is built of nothing else of ours.
from skin_ros.names import (
    CURVATURE,
    CURVATURE_REFERENCE,
    GROUND_TRUTH_CURVATURE,
    PRESSURE_MEASURED,
    RobotNames,
)

SEGMENTS = ('seg0', 'seg1')
ROBOT = RobotNames('skin')
SAMPLES = 16


def main():
    rate = float(sys.argv[1])
    stop = threading.Event()
    # As skin_ros.runner does: a signal only sets a flag, so no take is cut short by shutdown.
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('baseline')
    latest = {}
    for s in SEGMENTS:
        for topic, kind in ((CURVATURE, Vector3Stamped),
                            (GROUND_TRUTH_CURVATURE, Vector3Stamped),
                            (CURVATURE_REFERENCE, Vector3Stamped),
                            (PRESSURE_MEASURED, Float64MultiArray)):
            node.create_subscription(kind, ROBOT.segment(s)(topic),
                                     lambda m, k=(s, topic): latest.__setitem__(k, m), 10)
    # The same markers viz sends for two segments: two tubes, eight strips, two true tubes.
    markers = []
    for ns, count in (('estimated', 2), ('actuators', 8), ('true', 2)):
        for i in range(count):
            marker = Marker(ns=ns, id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
            marker.header.frame_id = ROBOT.base_frame
            marker.points = [Point(x=0.0, y=0.0, z=0.01 * k) for k in range(SAMPLES)]
            markers.append(marker)
    array = MarkerArray(markers=markers)
    pose_pubs = [node.create_publisher(PoseStamped, topic, 10) for s in SEGMENTS
                 for topic in (ROBOT.segment(s).tip_pose, ROBOT.segment(s).ground_truth_tip_pose)]
    marker_pub = node.create_publisher(MarkerArray, ROBOT.markers, 10)
    pose = PoseStamped()

    def publish():
        marker_pub.publish(array)
        for pub in pose_pubs:
            pub.publish(pose)

    node.create_timer(1.0 / rate, publish)
    try:
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
