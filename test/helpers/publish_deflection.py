"""Publish a fixed WhiskerDeflection message until told to stop (for the cross-process test)."""

import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException

from whisker_common.qos import SENSOR_STREAM
from whisker_interfaces.msg import WhiskerDeflection


def expected_message(index: int) -> WhiskerDeflection:
    msg = WhiskerDeflection(whisker_names=['r0w0', 'r0w1'], sample_period=0.001, num_samples=3)
    msg.first_sample_index = 3 * index
    msg.header.frame_id = 'head'
    msg.header.stamp.sec = 7
    msg.header.stamp.nanosec = index
    msg.hall_x = (np.arange(6, dtype=np.float32) * 0.125 + index).astype(np.float32)
    msg.hall_y = (-np.arange(6, dtype=np.float32) * 0.25).astype(np.float32)
    return msg


def main() -> None:
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('deflection_publisher')
    pub = node.create_publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
    counter = iter(range(10**9))
    node.create_timer(0.05, lambda: pub.publish(expected_message(next(counter))))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
