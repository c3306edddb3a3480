"""Write what the node graph would publish, straight from the simulator core, into a bag.

Experiments drive the ROS-free core (:class:`whisker_sim.simulator.WhiskerSimulator`) in one
process, which is far faster than the node graph, but their bags must be the bags a user
records from the graph: the same topics, message types, offered QoS and timestamps, written by
the project's bag writer (:class:`whisker_bringup.bag.BagWriter`). Messages are built with the
sim node's and whisk generator's own conversion functions (:mod:`whisker_sim.messages`,
:func:`whisker_sim.messages.cycle_message`) and serialised with rclpy.

Timestamps: the bag's log time of a message is the simulation time at which the graph would
publish it (what ``ros2 bag record --use-sim-time`` stores), i.e. the end of the batch of
samples it belongs to.
"""

from __future__ import annotations

import os
from typing import Any

from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

from whisker_bringup.bag import BagWriter
from whisker_bringup.bag.rosqos import qos_to_rosbag2
from whisker_common.closing import ClosedOnExit
from whisker_common.qos import COMMAND, SENSOR_STREAM

#: Topic (absolute, as a recorder stores it), message type and the QoS its publisher offers.
TOPICS: dict[str, tuple[str, QoSProfile]] = {
    '/whiskers/deflection': ('whisker_interfaces/msg/WhiskerDeflection', SENSOR_STREAM),
    '/whisk/cycle': ('whisker_interfaces/msg/WhiskCycle', COMMAND),
    '/sim/ground_truth': ('whisker_interfaces/msg/GroundTruth', SENSOR_STREAM),
    '/arm/pose': ('geometry_msgs/msg/PoseStamped', SENSOR_STREAM),
    '/xy_stage/pose': ('geometry_msgs/msg/PoseStamped', SENSOR_STREAM),
    '/mi/contact': ('whisker_interfaces/msg/ContactEvent', COMMAND),
    '/whiskers/joint_states': ('sensor_msgs/msg/JointState', SENSOR_STREAM),
}


class GraphBag(ClosedOnExit):
    """A bag of (a subset of) the graph's topics; ``write(topic, msg, log_time_ns)`` serialises.

    Use as a context manager; the bag (``metadata.yaml`` included) is complete after close.
    """

    def __init__(self, path: str | os.PathLike[str], topics: list[str], *, custom_data: dict[str, str]) -> None:
        unknown = [t for t in topics if t not in TOPICS]
        if unknown:
            raise ValueError(f'unknown topics {unknown}; known: {sorted(TOPICS)}')
        self._writer = BagWriter(path, custom_data=custom_data)
        self._ids: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        for topic in topics:
            msg_type, qos = TOPICS[topic]
            self._ids[topic] = self._writer.add_topic(topic, msg_type, offered_qos_profiles=[qos_to_rosbag2(qos)])
            self._seq[topic] = 0
        self.path = self._writer.path

    def write(self, topic: str, msg: Any, log_time_ns: int) -> None:
        self._writer.write(self._ids[topic], int(log_time_ns), serialize_message(msg), sequence=self._seq[topic])
        self._seq[topic] += 1

    def close(self) -> None:
        self._writer.close()
