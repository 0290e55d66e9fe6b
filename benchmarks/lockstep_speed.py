#!/usr/bin/env python3
"""Lockstep and realtime speed of the ROS stack over DDS (issue 3's targets).

1. The bound: a bare rclpy ping-pong between two processes, a JointState-sized CDR payload
   each way with the stack's QoS (reliable, keep last) -- one lockstep step is one such
   round trip. Bound real-time factor = step period / round trip.
2. ``rrrobot launch`` in lockstep at publish_rate = control_rate = 200 Hz on the roll-yaw
   model (Gait 3): real-time factor, and its share of the bound. Target: >= 5x and >= 70 %.
3. ``rrrobot launch --realtime`` at 200 Hz for 60 s: period jitter of the simulator's command
   loop (p99 <= 1 ms), watchdog trips (0), dropped commands (0).

Each run gets its own ROS_DOMAIN_ID and localhost discovery. Run:
``.venv/bin/python benchmarks/lockstep_speed.py [--sim-seconds 20] [--realtime-seconds 60]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

PING_TOPIC = "rrrobot_bench_ping"
PONG_TOPIC = "rrrobot_bench_pong"


def ponger() -> None:
    """Child process: echo every ping back."""
    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py.qos import STATE
    from rrrobot_msgs_py.ros import message_class, qos_profile

    rclpy.init()
    node = Node("bench_pong")
    joint_state = message_class("sensor_msgs/msg/JointState")
    pub = node.create_publisher(joint_state, PONG_TOPIC, qos_profile(STATE))
    node.create_subscription(joint_state, PING_TOPIC, lambda raw: pub.publish(raw), qos_profile(STATE),
                             raw=True)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def ping_pong(trips: int) -> np.ndarray:
    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py import conversions
    from rrrobot_msgs_py.qos import STATE
    from rrrobot_msgs_py.ros import message_class, qos_profile

    child = subprocess.Popen([sys.executable, __file__, "--ponger"], env=dict(os.environ))
    rclpy.init()
    node = Node("bench_ping")
    joint_state = message_class("sensor_msgs/msg/JointState")
    pub = node.create_publisher(joint_state, PING_TOPIC, qos_profile(STATE))
    got: list[float] = []
    node.create_subscription(joint_state, PONG_TOPIC, lambda raw: got.append(time.perf_counter()),
                             qos_profile(STATE), raw=True)
    payload = conversions.joint_state(0, "roll_yaw", (0.1, 0.2), (0.3, 0.4), (0.0, 0.0),
                                      0.0, 0.0, 0.0, 0.0).encode()
    times = []
    try:
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:  # discovery
            pub.publish(payload)
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(trips):
            got.clear()
            start = time.perf_counter()
            pub.publish(payload)
            while not got:
                rclpy.spin_once(node, timeout_sec=1.0)
            times.append(got[0] - start)
    finally:
        child.send_signal(2)
        child.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()
    return np.array(times)


def run_launch(args: list[str]) -> str:
    out = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "launch", "-q", *args],
                         capture_output=True, text=True, env=dict(os.environ), check=True, timeout=900)
    return out.stdout


def summary_value(text: str, key: str) -> float:
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == key:
            return float(parts[1])
    raise KeyError(key)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ponger", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--trips", type=int, default=2000)
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--realtime-seconds", type=float, default=60.0)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "100")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.ponger:
        ponger()
        return
    rtt = ping_pong(args.trips)
    median = float(np.median(rtt))
    bound = 0.005 / median
    print(f"ping-pong: {len(rtt)} round trips, median {median * 1e3:.3f} ms, "
          f"p99 {np.percentile(rtt, 99) * 1e3:.3f} ms -> lockstep bound at 200 Hz {bound:.2f}x")
    text = run_launch(["--gait", "gait3", "--duration", str(args.sim_seconds)])
    rtf = summary_value(text, "real_time_factor")
    print(f"lockstep launch, 200 Hz, {args.sim_seconds:g} s sim: {rtf:.2f}x real time, "
          f"{rtf / bound:.0%} of the ping-pong bound (targets: >= 5x, >= 70 %)")
    if args.realtime_seconds > 0:
        text = run_launch(["--gait", "gait3", "--realtime", "--duration", str(args.realtime_seconds)])
        for key in ("period_jitter_p99_ms", "watchdog_trips", "dropped_commands", "real_time_factor"):
            try:
                print(f"realtime {key}: {summary_value(text, key):g}")
            except KeyError:
                print(f"realtime {key}: not reported")


if __name__ == "__main__":
    main()
