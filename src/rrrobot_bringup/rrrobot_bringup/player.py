"""``rrrobot play``: publish a bag's messages on their topics, paced by their log times.

Each topic is published raw with the QoS recorded in its ``offered_qos_profiles``; ``/clock``
is played as recorded, or, for a bag without it, published from the log times, so nodes on
sim time follow the bag. With ``--loop`` time keeps increasing: loop k moves ``/clock`` and
every header stamp by k (span + step), span the bag's length and step its sample period, so
a node never sees time go back.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np
import yaml

from rrrobot_bags import BagError, BagMessage, BagReader
from rrrobot_msgs_py import names
from rrrobot_msgs_py.cdr import CdrError, shift_leading_time
from rrrobot_msgs_py.messages import ClockMsg
from rrrobot_msgs_py.qos import QosSpec


def recorded_qos(offered: str) -> QosSpec:
    """The first profile of an ``offered_qos_profiles`` YAML string (rosbag2 v8 or v9 form)."""
    try:
        profiles = yaml.safe_load(offered) if offered else None
    except yaml.YAMLError:
        profiles = None
    if not profiles or not isinstance(profiles, list) or not isinstance(profiles[0], dict):
        return QosSpec()
    p = profiles[0]
    # Metadata version 8 stores the rmw enum values, version 9 their lower-case names.
    enums: dict[object, str] = {("reliability", 1): "reliable", ("reliability", 2): "best_effort",
                                ("durability", 1): "transient_local", ("durability", 2): "volatile",
                                ("history", 1): "keep_last", ("history", 2): "keep_all"}
    reliability, durability, history = (enums.get((key, p.get(key)), p.get(key))
                                        for key in ("reliability", "durability", "history"))
    return QosSpec(
        reliability=reliability if reliability in ("reliable", "best_effort") else "reliable",
        durability=durability if durability in ("volatile", "transient_local") else "volatile",
        history=history if history in ("keep_last", "keep_all") else "keep_last",
        depth=int(p.get("depth") or 10) or 10,
    )


def select_messages(reader: BagReader, topics: Iterable[str] | None, start_offset: float,
                    namespace: str = "") -> tuple[list[str], list[BagMessage]]:
    info = reader.info
    if topics:
        wanted = [names.resolve(t, namespace) for t in topics]
        missing = [t for t in wanted if t not in info.topics]
        if missing:
            raise BagError(f"{', '.join(missing)} not in {reader.path}; "
                           f"it has {', '.join(sorted(info.topics))}")
    else:
        wanted = sorted(info.topics)
    begin = info.start_ns + round(start_offset * 1e9)
    return wanted, [m for m in reader.messages(wanted) if m.log_time_ns >= begin]


def loop_period_ns(clock_times_ns: Sequence[int]) -> int:
    """How far each loop moves time on: the span of the played times plus one step, the
    median gap between distinct consecutive times (1 ns for a single instant)."""
    gaps = np.diff(np.unique(np.asarray(clock_times_ns, dtype=np.int64)))
    step = int(np.median(gaps)) if len(gaps) else 1
    return int(max(clock_times_ns) - min(clock_times_ns)) + step


def _clock_times(messages: Iterable[BagMessage]) -> list[int]:
    """The times the bag's ``/clock`` messages carry (those that decode)."""
    times = []
    for message in messages:
        if message.topic == names.CLOCK:
            with contextlib.suppress(CdrError):
                times.append(ClockMsg.decode(message.data).stamp_ns)
    return times


def starts_with_header(message_class: type) -> bool:
    """True for message types whose first field is a std_msgs/Header (their stamp opens the
    CDR payload)."""
    fields: dict[str, str] = message_class.get_fields_and_field_types()  # type: ignore[attr-defined]
    return next(iter(fields.items()), None) == ("header", "std_msgs/Header")


def play(
    path: str | Path,
    *,
    rate: float = 1.0,
    loop: bool = False,
    topics: Iterable[str] | None = None,
    start_offset: float = 0.0,
    allow_truncated: bool = False,
    wait_for_subscribers: float = 0.0,
    echo: Callable[[str], None] = print,
    progress: Callable[[float, float], None] | None = None,
) -> dict[str, int]:
    """Play a bag; returns how many messages went out per topic.

    Raises
    ------
    BagError
        Missing, non-MCAP, non-ROS or (unless ``allow_truncated``) truncated file, unknown
        topics, or a type this installation cannot publish.
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from rrrobot_msgs_py.ros import StopRequest, message_class, qos_profile, topic_qos

    if not rate > 0.0:
        raise BagError(f"--rate must be > 0, got {rate}")
    reader = BagReader(path)
    info = reader.info
    if info.truncated and not allow_truncated:
        raise BagError(f"{reader.path} is truncated ({info.problem}); {info.message_count} messages "
                       "in complete chunks can be played with --allow-truncated")
    wanted, messages = select_messages(reader, topics, start_offset)
    if not messages:
        raise BagError(f"nothing to play in {reader.path} after {start_offset} s")
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    node = Node("rrrobot_player")
    sent = dict.fromkeys(wanted, 0)
    try:
        publishers = {}
        stamped = {names.CLOCK}  # topics whose time moves on with each loop
        for topic in wanted:
            type_name = info.topics[topic].type_name
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError) as exc:
                raise BagError(f"cannot publish {topic}: message type {type_name} is not installed") from exc
            publishers[topic] = node.create_publisher(
                cls, topic, qos_profile(recorded_qos(info.topics[topic].offered_qos_profiles)))
            if starts_with_header(cls):
                stamped.add(topic)
        clock = None
        if names.CLOCK not in info.topics:
            clock = node.create_publisher(message_class("rosgraph_msgs/msg/Clock"), names.CLOCK,
                                          topic_qos(names.CLOCK))
        if wait_for_subscribers > 0:
            deadline = time.monotonic() + wait_for_subscribers
            others = [p for t, p in publishers.items() if t != names.CLOCK]
            while time.monotonic() < deadline and not stop.requested and not all(
                    p.get_subscription_count() > 0 for p in others):
                time.sleep(0.05)
            time.sleep(0.3)  # matching completes a little after discovery
        span = (messages[-1].log_time_ns - messages[0].log_time_ns) / 1e9
        echo(f"rrrobot play: {len(messages)} messages on {len(wanted)} topics, {span:.2f} s at {rate:g}x")
        period_ns = loop_period_ns(_clock_times(messages) or [m.log_time_ns for m in messages])
        offset_ns = 0
        while not stop.requested:
            start_wall = time.monotonic()
            first = messages[0].log_time_ns
            for k, message in enumerate(messages):
                if stop.requested:
                    break
                delay = start_wall + (message.log_time_ns - first) / 1e9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock is not None:
                    clock.publish(ClockMsg(message.log_time_ns + offset_ns).encode())
                data = message.data
                if offset_ns and message.topic in stamped:
                    with contextlib.suppress(CdrError):  # a payload it cannot read goes as recorded
                        data = shift_leading_time(data, offset_ns)
                publishers[message.topic].publish(data)
                sent[message.topic] += 1
                if progress is not None and k % 200 == 0:
                    progress((message.log_time_ns - first) / 1e9, span)
            if not loop:
                break
            offset_ns += period_ns
        for publisher in (*publishers.values(), *([clock] if clock is not None else [])):
            # Reliable samples reach their readers before the writers go (bounded).
            publisher.wait_for_all_acked(Duration(seconds=1))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return sent
