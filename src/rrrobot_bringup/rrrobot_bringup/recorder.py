"""Recording live topics into a rosbag2-compatible MCAP file, raw, with sim-time log times.

Subscriptions are raw (the CDR bytes go to the file untouched) with the QoS the stack's
publishers offer, so nothing is re-serialized and a latched topic is still delivered to a
late recorder. The log time of a message is its header stamp where it has one, the clock
value for ``/clock``, and the recorder's sim time otherwise. A stamped message identical to
the one just before it on its topic is a lockstep resend of the same sample (the simulator
sends a state again while it waits for its answer, and the controller answers again): it is
written once, so two identical runs give identical bags however their timing went.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from rclpy.node import Node

from rrrobot_bags import BagError, BagWriter
from rrrobot_bags.writer import TopicRows
from rrrobot_msgs_py import names
from rrrobot_msgs_py.qos import TOPIC_QOS, QosSpec
from rrrobot_msgs_py.ros import add_local_reader, message_class, qos_profile, remove_local_reader

STACK_TOPICS = (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS, names.GAIT,
                names.LEG_TARGETS, names.GAIT_REFERENCE, names.ODOM, names.DIAGNOSTICS,
                names.GROUND_TRUTH, names.ROBOT_MARKERS)
"""What ``rrrobot launch --record`` and ``rrrobot record`` take by default."""


_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time right after the CDR header
CLOCK_TYPE = names.TOPIC_TYPES[names.CLOCK]
_STAMP_FIRST = names.STAMPED_TYPES | {CLOCK_TYPE}


_STAMP_OF_FIRST_ELEMENT = frozenset({"visualization_msgs/msg/MarkerArray"})
"""Arrays whose first element's header stamp (after the uint32 count) is the message's time."""


def log_time_ns(type_name: str, data: bytes, clock: Callable[[], int]) -> int:
    """Sim time of a message: its header stamp, the clock value, or else ``clock()``."""
    if type_name in _STAMP_FIRST and len(data) >= 12:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        return int(sec * 1_000_000_000 + nanosec)
    if type_name in _STAMP_OF_FIRST_ELEMENT and len(data) >= 16 and data[4:8] != b"\0\0\0\0":
        sec, nanosec = _STAMP.unpack_from(data, 8)
        return int(sec * 1_000_000_000 + nanosec)
    return clock()


def count_matches(counts: dict[str, int], topic: str) -> Any:
    """Subscription event callbacks keeping ``counts[topic]`` at the number of publishers the
    subscription is matched with. Discovery (the graph) sees an endpoint before DDS has
    matched it, and a volatile sample published in between is lost to this reader."""
    from rclpy.event_handler import SubscriptionEventCallbacks

    counts.setdefault(topic, 0)

    def matched(info: Any) -> None:
        counts[topic] = int(info.current_count)

    return SubscriptionEventCallbacks(matched=matched)


FLUSH_PERIOD = 0.5
"""Wall seconds between flushes: after a SIGKILL everything older is on disk."""


def offered_qos(node: Node, topic: str, fallback: QosSpec) -> QosSpec:
    """The QoS to subscribe with, adapted to the publishers already there (as rosbag2 does):
    reliable only if every publisher is, transient local only if every publisher is."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return fallback
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QosSpec(reliability="reliable" if reliable else "best_effort",
                   durability="transient_local" if latched else "volatile",
                   history=fallback.history, depth=fallback.depth)


class Recorder:
    """Records named topics into ``bag``, subscribing to each once it is known.

    Stack topics are subscribed at once with the stack's QoS; any other topic is subscribed
    when it appears in the graph (:meth:`discover`), with its publishers' QoS and the
    definition of its type from the ament share directories. ``on_message(topic, data)``
    sees every message after it is written. A write error ends recording and is kept in
    :attr:`failure`. With ``end_ns``, messages whose log time is later
    are not written: a run of duration D holds exactly the samples of [0, D] on every topic,
    however long the stack takes to stop. Topics in ``local`` are taken from this process's
    own publishers (:func:`rrrobot_msgs_py.ros.add_local_reader`), not through DDS: every
    sample, in publish order, and never behind; :meth:`close` lets go of them.
    """

    def __init__(self, node: Node, bag: BagWriter, topics: Iterable[str], namespace: str = "",
                 on_message: Callable[[str, bytes], None] | None = None, *,
                 announce: bool = True, end_ns: int | None = None, local: Iterable[str] = ()) -> None:
        self.node = node
        self._local = {names.resolve(t, namespace) for t in local}
        self._local_readers: list[tuple[str, Callable[[bytes], None]]] = []
        self.end_ns = end_ns
        self.sim_now_ns = 0
        """The latest /clock value: the log time of messages without a stamp. The recorder
        follows /clock itself rather than through a node on sim time, whose own /clock
        subscription beside this one made rclpy's EventsExecutor stop delivering one of them."""
        self.latest_ns: dict[str, int] = {}
        """The latest log time seen on each topic."""
        self.resends: dict[str, int] = {}
        self.matched: dict[str, int] = {}
        """Publishers each subscription is matched with now (not only discovered)."""
        self.failure: BagError | None = None
        """The write error that ended recording (a callback must not raise it: rclpy would
        log a traceback), for the spinning loop to raise."""
        self._last: dict[str, bytes] = {}
        self._buffered: list[tuple[str, int, bytes]] = []
        """Messages taken since the last :meth:`flush`, in arrival order."""
        self._announce = announce
        self.bag = bag
        self.received: dict[str, int] = {}
        self._on_message = on_message
        self._pending: dict[str, str] = {}
        known = {names.resolve(t, namespace): t for t in names.TOPIC_TYPES}
        for topic in topics:
            resolved = names.resolve(topic, namespace)
            if resolved in known:
                short = known[resolved]
                self._subscribe(resolved, names.TOPIC_TYPES[short], TOPIC_QOS.get(short, QosSpec()))
            else:
                self._pending[resolved] = topic
        if names.CLOCK not in self.received:
            self.node.create_subscription(message_class(CLOCK_TYPE), names.CLOCK, self._follow_clock,
                                          qos_profile(TOPIC_QOS[names.CLOCK]), raw=True)
        self.discover()

    def _subscribe(self, topic: str, type_name: str, qos: QosSpec, definition: str | None = None) -> None:
        self.bag.add_topic(topic, type_name, qos, definition=definition)
        self.received[topic] = 0
        write = functools.partial(self._write, topic, type_name)
        if topic in self._local:
            add_local_reader(topic, write)
            self._local_readers.append((topic, write))
        else:
            self.node.create_subscription(message_class(type_name), topic, write, qos_profile(qos),
                                          raw=True, event_callbacks=count_matches(self.matched, topic))
        if self._announce:
            self.node.get_logger().info(f"recording {topic} [{type_name}]")

    def close(self) -> None:
        """Stop taking samples from this process's publishers; write what is buffered."""
        for topic, reader in self._local_readers:
            remove_local_reader(topic, reader)
        self._local_readers.clear()
        self.write_buffered()

    def flush(self) -> None:
        """Write what is buffered and flush the bag: after a SIGKILL everything older is on
        disk. A write error is kept in :attr:`failure`."""
        self.write_buffered()
        if self.failure is None:
            try:
                self.bag.flush()
            except BagError as exc:
                self.failure = exc

    def write_buffered(self) -> None:
        """Write the messages taken since the last call, in one :meth:`BagWriter.write_rows`
        (a topic's messages grouped by size): the bag of one ``write`` per message in arrival
        order, without its few microseconds of Python per message in the step loop."""
        buffered, self._buffered = self._buffered, []
        if not buffered or self.failure is not None:
            return
        groups: dict[tuple[str, int], list[int]] = {}
        for k, (topic, _, data) in enumerate(buffered):
            groups.setdefault((topic, len(data)), []).append(k)
        batch = []
        for (topic, size), ks in groups.items():
            rows = np.frombuffer(b"".join([buffered[k][2] for k in ks]), np.uint8).reshape(len(ks), size)
            batch.append(TopicRows(topic, np.array(ks, np.int64),
                                   np.array([buffered[k][1] for k in ks], np.int64), rows))
        try:
            self.bag.write_rows(batch)
        except BagError as exc:  # disk full: the caller stops and says so, once
            self.failure = exc

    def discover(self) -> None:
        """Subscribe to pending topics that have appeared in the graph."""
        from rrrobot_msgs_py.definitions import full_definition

        if not self._pending:
            return
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._pending and types:
                type_name = types[0]
                qos = offered_qos(self.node, topic, QosSpec(history="keep_all", depth=1000))
                self._subscribe(topic, type_name, qos, definition=full_definition(type_name))
                del self._pending[topic]

    def _follow_clock(self, data: bytes) -> None:
        self.sim_now_ns = log_time_ns(CLOCK_TYPE, data, lambda: self.sim_now_ns)

    def _now(self) -> int:
        return self.sim_now_ns

    def _write(self, topic: str, type_name: str, data: bytes) -> None:
        if topic == names.CLOCK:
            self._follow_clock(data)
        log_time = log_time_ns(type_name, data, self._now)
        if log_time > self.latest_ns.get(topic, -1):
            self.latest_ns[topic] = log_time
        if type_name in _STAMP_FIRST and self._last.get(topic) == data:
            self.resends[topic] = self.resends.get(topic, 0) + 1
        elif self.failure is None and (self.end_ns is None or log_time <= self.end_ns):
            self._buffered.append((topic, log_time, data))
            self.received[topic] += 1
            if type_name in _STAMP_FIRST:
                self._last[topic] = data
        if self._on_message is not None:
            self._on_message(topic, data)


DRAIN_QUIET = 0.3
DRAIN_LIMIT = 30.0


def drain(executor: Any, recorder: Recorder, quiet: float = DRAIN_QUIET) -> None:
    """Take what DDS already delivered: a stop must not drop samples waiting in the queues.

    Spins until nothing new arrived for ``quiet`` s (at most ``DRAIN_LIMIT`` s).
    """
    import time

    deadline = time.monotonic() + DRAIN_LIMIT
    quiet_since = time.monotonic()
    seen = sum(recorder.received.values())
    while time.monotonic() < deadline and time.monotonic() - quiet_since < quiet:
        executor.spin_once(timeout_sec=0.05)
        now_seen = sum(recorder.received.values())
        if now_seen != seen:
            seen, quiet_since = now_seen, time.monotonic()


def record(bag: BagWriter, topics: list[str], *, namespace: str = "", duration: float | None = None,
           echo: Callable[[str], None] = print) -> dict[str, int]:
    """Record into ``bag`` until SIGINT/SIGTERM (or ``duration`` sim seconds); returns
    messages per topic. The caller closes the bag."""
    import time

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rrrobot_msgs_py.ros import StopRequest, make_executor

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    node = Node("rrrobot_recorder", namespace=namespace or None)
    executor = make_executor()
    executor.add_node(node)
    try:
        end_ns = None if duration is None else round(duration * 1e9)
        recorder = Recorder(node, bag, topics or list(STACK_TOPICS), namespace, end_ns=end_ns)
        echo(f"rrrobot record: writing {bag.path}; Ctrl-C to stop")
        last_flush = last_discover = time.monotonic()
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            if recorder.failure is not None:
                raise recorder.failure
            now = time.monotonic()
            if now - last_flush >= FLUSH_PERIOD:
                recorder.flush()
                last_flush = now
            if now - last_discover >= 0.5:
                recorder.discover()
                last_discover = now
            if end_ns is not None and recorder.sim_now_ns >= end_ns:
                break
        drain(executor, recorder)
        recorder.write_buffered()
        if recorder.failure is not None:
            raise recorder.failure
        return dict(recorder.received)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
