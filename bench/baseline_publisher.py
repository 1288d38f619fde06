"""Baseline of the driver benchmark: an rclpy node that only publishes what the driver does."""

import sys

from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray, MultiArrayDimension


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
    pubs = [(node.create_publisher(Float64MultiArray, f'/skin/{s}/sensors/raw', 10),
             node.create_publisher(Float64MultiArray, f'/skin/{s}/pressure/measured', 10),
             node.create_publisher(Float64MultiArray, f'/skin/{s}/pressure/applied', 10),
             node.create_publisher(Vector3Stamped, f'/skin/{s}/ground_truth/curvature', 10))
            for s in names]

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
