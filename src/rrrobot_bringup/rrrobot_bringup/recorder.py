"""Recording live topics into a rosbag2-compatible MCAP file, raw, with sim-time log times.

Subscriptions are raw (the CDR bytes go to the file untouched) with the QoS the stack's
publishers offer, so nothing is re-serialized and a latched topic is still delivered to a
late recorder. The log time of a message is its header stamp where it has one, the clock
value for ``/clock``, and the recorder's sim time otherwise.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable

from rclpy.node import Node

from rrrobot_msgs_py import names
from rrrobot_msgs_py.bag import BagWriter
from rrrobot_msgs_py.cdr import CdrReader
from rrrobot_msgs_py.qos import TOPIC_QOS, QosSpec
from rrrobot_msgs_py.ros import message_class, qos_profile

STACK_TOPICS = (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS, names.GAIT,
                names.LEG_TARGETS, names.GAIT_REFERENCE, names.ODOM, names.DIAGNOSTICS)
"""What ``rrrobot launch --record`` and ``rrrobot record`` take by default."""


def log_time_ns(type_name: str, data: bytes, fallback_ns: int) -> int:
    """Sim time of a message: header stamp, clock value, or ``fallback_ns``."""
    if type_name in names.STAMPED_TYPES or type_name == "rosgraph_msgs/msg/Clock":
        try:
            return CdrReader(data).time()
        except ValueError:
            return fallback_ns
    return fallback_ns


class Recorder:
    """Subscribes ``topics`` on ``node`` and appends every message to ``bag``."""

    def __init__(self, node: Node, bag: BagWriter, topics: Iterable[str], namespace: str = "",
                 on_message: Callable[[str, bytes], None] | None = None) -> None:
        self.node = node
        self.bag = bag
        self.received: dict[str, int] = {}
        for topic in topics:
            type_name = names.TOPIC_TYPES[topic]
            qos = TOPIC_QOS.get(topic, QosSpec())
            resolved = names.resolve(topic, namespace)
            bag.add_topic(resolved, type_name, qos)
            self.received[resolved] = 0
            # A partial, not a closure with default arguments: rclpy counts a callback's
            # parameters to decide whether to pass MessageInfo as the second one.
            node.create_subscription(message_class(type_name), resolved,
                                     functools.partial(self._write, resolved, type_name),
                                     qos_profile(qos), raw=True)
        self._on_message = on_message

    def _write(self, topic: str, type_name: str, data: bytes) -> None:
        now = self.node.get_clock().now().nanoseconds
        self.bag.write(topic, log_time_ns(type_name, data, now), data)
        self.received[topic] += 1
        if self._on_message is not None:
            self._on_message(topic, data)
