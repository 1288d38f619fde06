"""Baseline of the driver benchmark: an rclpy node that only publishes what the driver does."""

import sys

from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

# The names only (pure Python): the baseline builds its messages with nothing of ours.
from skin_ros.names import SegmentNames


def array(values, label):
    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    msg.data = [float(v) for v in values]
    return msg


def main():
    rate, segments = float(sys.argv[1]), int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('baseline')
    names = [f'seg{i}' for i in range(segments)]
    segments = [SegmentNames('skin', s) for s in names]
    pubs = [(node.create_publisher(Float64MultiArray, s.sensors_raw, 10),
             node.create_publisher(Float64MultiArray, s.pressure_measured, 10),
             node.create_publisher(Float64MultiArray, s.pressure_applied, 10),
             node.create_publisher(Vector3Stamped, s.ground_truth_curvature, 10))
            for s in segments]

    def publish():
        stamp = node.get_clock().now().to_msg()
        for raw, measured, applied, truth in pubs:
            raw.publish(array([22925.0, 24025.0, 22921.0, 23373.0, 22926.0, 22930.0], 'sensor'))
            measured.publish(array([0.0, 0.0, 0.0, 0.0], 'actuator'))
            applied.publish(array([0.0, 0.0, 0.0, 0.0], 'actuator'))
            msg = Vector3Stamped()
            msg.header.stamp = stamp
            truth.publish(msg)

    node.create_timer(1.0 / rate, publish)
    print('publishing', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
