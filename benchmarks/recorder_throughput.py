#!/usr/bin/env python3
"""Recorder throughput for the stack's message mix (issue 4's target).

In one process: the raw ``mcap`` writer (the baseline) and our BagWriter on the same
pre-serialized messages. Then end to end over DDS: a publisher process sends the mix as fast
as reliable keep-all QoS lets it, ``rrrobot record`` writes it; published and written are
counted, so loss is measured, not assumed; the end-to-end time runs until the recorder has
acknowledged every sample. Target: >= 20,000 messages/s and >= 60 % of the
raw writer, with zero loss.

Run: ``.venv/bin/python benchmarks/recorder_throughput.py [--messages 60000]``.
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from rrrobot_bags import BagReader, BagWriter
from rrrobot_msgs_py import names
from rrrobot_msgs_py.definitions import full_definition
from rrrobot_msgs_py.qos import TOPIC_QOS

ROOT = Path(__file__).resolve().parents[1]
MIX_SOURCE = ROOT / "bags" / "gait1_roll_yaw.mcap"


def message_mix(count: int) -> list[tuple[str, str, bytes]]:
    """(topic, type, data) cycling through a golden bag's messages: the stack's real mix."""
    reader = BagReader(MIX_SOURCE)
    base = [(m.topic, m.type_name, m.data) for m in reader.messages()]
    return [base[k % len(base)] for k in range(count)]


def raw_mcap(mix: list[tuple[str, str, bytes]]) -> float:
    writer = Writer(io.BytesIO(), chunk_size=256 * 1024, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library="bench")
    channels = {}
    for topic, type_name, _ in mix:
        if topic not in channels:
            schema = writer.register_schema(type_name, "ros2msg", full_definition(type_name).encode())
            channels[topic] = writer.register_channel(topic, "cdr", schema)
    start = time.perf_counter()
    for k, (topic, _, data) in enumerate(mix):
        writer.add_message(channels[topic], log_time=k, data=data, publish_time=k)
    writer.finish()
    return len(mix) / (time.perf_counter() - start)


def ours(mix: list[tuple[str, str, bytes]], directory: Path) -> float:
    with BagWriter(directory / "ours.mcap") as bag:
        for topic, type_name, _ in mix:
            short = topic.lstrip("/") if topic != names.CLOCK else topic
            bag.add_topic(topic, type_name, TOPIC_QOS[short])
        start = time.perf_counter()
        for k, (topic, _, data) in enumerate(mix):
            bag.write(topic, k, data)
    return len(mix) / (time.perf_counter() - start)


def blaster(count: int) -> None:
    """Child: publish ``count`` messages of the mix as fast as the QoS allows."""
    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py.ros import message_class, qos_profile

    rclpy.init()
    node = Node("bench_blaster")
    mix = message_mix(count)
    pubs = {}
    for topic, type_name, _ in mix:
        if topic not in pubs:
            short = topic.lstrip("/") if topic != names.CLOCK else topic
            qos = qos_profile(TOPIC_QOS[short])
            pubs[topic] = node.create_publisher(message_class(type_name), topic, qos)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not all(p.get_subscription_count() for p in pubs.values()):
        time.sleep(0.05)
    time.sleep(0.5)
    from rclpy.duration import Duration

    start = time.perf_counter()
    for topic, _, data in mix:
        pubs[topic].publish(data)
    # End to end: the clock stops when the recorder has acknowledged every sample.
    acked = all(p.wait_for_all_acked(Duration(seconds=120)) for p in pubs.values())
    elapsed = time.perf_counter() - start
    print(f"{count} {elapsed} {int(acked)}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def sink() -> None:
    """Child: subscribe to the mix and only count (the transport's own limit)."""
    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py.ros import StopRequest, make_executor, message_class, qos_profile

    rclpy.init()
    node = Node("bench_sink")
    count = [0]
    for topic in sorted({t for t, _, _ in message_mix(200)}):
        short = topic if topic == names.CLOCK else topic.lstrip("/")
        node.create_subscription(message_class(names.TOPIC_TYPES[short]), topic,
                                 lambda data: count.__setitem__(0, count[0] + 1),
                                 qos_profile(TOPIC_QOS[short]), raw=True)
    stop = StopRequest()
    stop.install()
    executor = make_executor()
    executor.add_node(node)
    while not stop.requested:
        executor.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()


def over_dds(count: int, directory: Path, *, record: bool) -> tuple[float, int, int | None]:
    """Publish ``count`` messages to ``rrrobot record`` (or to a do-nothing sink)."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", "101")
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = directory / "dds.mcap"
    topics = sorted({t for t, _, _ in message_mix(200)})
    command = ([sys.executable, "-m", "rrrobot_bringup.cli", "record", "-o", str(out), *topics] if record
               else [sys.executable, __file__, "--sink"])
    recorder = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    result = subprocess.run([sys.executable, __file__, "--blaster", str(count)], env=env,
                            capture_output=True, text=True, check=True, timeout=600)
    published, elapsed, acked = result.stdout.split()
    if acked != "1":
        print("warning: the recorder did not acknowledge every sample within 120 s")
    recorder.send_signal(signal.SIGINT)
    recorder.wait(timeout=60)
    written = BagReader(out).info.message_count if record else None
    return int(published) / float(elapsed), int(published), written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=60000)
    parser.add_argument("--blaster", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--sink", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.blaster:
        blaster(args.blaster)
        return
    if args.sink:
        sink()
        return
    mix = message_mix(args.messages)
    with tempfile.TemporaryDirectory() as tmp:
        baseline = raw_mcap(mix)
        mine = ours(mix, Path(tmp))
        transport, _, _ = over_dds(args.messages, Path(tmp), record=False)
        rate, published, written = over_dds(args.messages, Path(tmp), record=True)
    assert written is not None
    print(f"stack message mix from {MIX_SOURCE.name}, {args.messages} messages, zstd chunks")
    print(f"raw mcap writer          {baseline:10.0f} msg/s   (baseline)")
    print(f"BagWriter, in process    {mine:10.0f} msg/s   {mine / baseline:6.1%} of raw")
    print(f"DDS to a counting sink   {transport:10.0f} msg/s   (rclpy publisher -> subscriber limit)")
    print(f"rrrobot record over DDS  {rate:10.0f} msg/s   {rate / baseline:6.1%} of raw, "
          f"{rate / transport:6.1%} of the sink; published {published}, written {written}, "
          f"lost {published - written}")


if __name__ == "__main__":
    main()
