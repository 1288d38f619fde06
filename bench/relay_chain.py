"""The latency baseline: bare rclpy nodes relaying along the controller's hops, one per process.

``source``: 100 Hz of sensors/raw-sized arrays, as the driver publishes; ``relay``: each one
republished at once as a stamped vector (stamp = its reception by the middleware, as the estimator
times a sample: skin_ros.sample_time); ``command``: each vector republished at once, as the
controller runs a period on the sample that makes it due.
Nothing else; with a third argument ``yield``, each node gives up the CPU after publishing, as
ours do after their latency-critical publishes (skin_ros.timing.yield_to_readers).
"""

import os
import sys

from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.time import Time
from std_msgs.msg import Float64MultiArray


def main():
    role = sys.argv[1]
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 100.0
    yielding = len(sys.argv) > 3 and sys.argv[3] == 'yield'
    rclpy.init()
    node = rclpy.create_node(f'relay_{role}')
    if role == 'source':
        publisher = node.create_publisher(Float64MultiArray, '/relay/raw', 10)
        data = [22925.0, 24025.0, 22921.0, 23373.0, 22926.0, 22930.0]
        node.create_timer(1.0 / rate, lambda: publisher.publish(Float64MultiArray(data=data)))
    elif role == 'relay':
        publisher = node.create_publisher(Vector3Stamped, '/relay/curvature', 10)

        def relay(msg, info):
            out = Vector3Stamped()
            out.header.stamp = Time(nanoseconds=info['received_timestamp']).to_msg()
            out.vector.x = msg.data[0]
            publisher.publish(out)
            if yielding:
                os.sched_yield()

        node.create_subscription(Float64MultiArray, '/relay/raw', relay, 10)
    else:
        # As the controller: a period runs on the sample that makes it due (every sample at
        # the source's rate), the result published at once.
        publisher = node.create_publisher(Vector3Stamped, '/relay/command', 10)

        def command(msg):
            publisher.publish(msg)
            if yielding:
                os.sched_yield()

        node.create_subscription(Vector3Stamped, '/relay/curvature', command, 10)
    print('relaying', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
