#!/usr/bin/env python3
"""Speed of ``rrrobot launch`` from the shell: bring-up, lockstep, the bound DDS sets, the step's cost.

1. Anchors, measured first in the same run: a bare rclpy ping-pong of a JointState-sized CDR
   payload with the stack's QoS (reliable, keep-all) -- one lockstep step is at least one such
   round trip -- between two processes (what the nodes pay with ``--processes``) and between
   two nodes of one process on one EventsExecutor (what the composed stack pays). Bound
   real-time factor = step period (5 ms) / round trip.
2. ``rrrobot launch --gait gait3 --duration S`` (composed, the default) as a user types it,
   timed from the shell: the real-time factor including bring-up and shutdown, the bring-up
   (command start to the first state, ``bring_up_s``), the lockstep loop's own real-time
   factor and its share of the bounds. Targets (issue 10): >= 10x including bring-up,
   bring-up < 1 s, the loop >= 50 % of the two-process ping-pong bound.
3. The same with ``--processes`` (one process per node).
4. Where a composed step's time goes (benchmarks/step_cost.py).
5. ``rrrobot launch --realtime`` at 200 Hz: period jitter of the simulator's command loop
   (p99 <= 1 ms), watchdog trips (0), dropped commands (0).

Each launch is repeated (``--runs``) on a machine others may share: every run is printed and
the median is the figure. Run:
``.venv/bin/python benchmarks/lockstep_speed.py [--sim-seconds 20] [--runs 3] [--realtime-seconds 60]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import claim_domain

PING_TOPIC = "rrrobot_bench_ping"
PONG_TOPIC = "rrrobot_bench_pong"
STEP_SECONDS = 0.005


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


def ping_pong(trips: int, *, one_process: bool) -> np.ndarray:
    """Round trips (s): to a ponger process, or to a second node of this process."""
    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py import conversions
    from rrrobot_msgs_py.qos import STATE
    from rrrobot_msgs_py.ros import make_executor, message_class, qos_profile

    child = None if one_process else subprocess.Popen([sys.executable, __file__, "--ponger"],
                                                      env=dict(os.environ))
    rclpy.init()
    node = Node("bench_ping")
    joint_state = message_class("sensor_msgs/msg/JointState")
    pub = node.create_publisher(joint_state, PING_TOPIC, qos_profile(STATE))
    got: list[float] = []
    node.create_subscription(joint_state, PONG_TOPIC, lambda raw: got.append(time.perf_counter()),
                             qos_profile(STATE), raw=True)
    executor = make_executor("events" if one_process else "single")
    executor.add_node(node)
    if one_process:
        pong = Node("bench_pong")
        echo = pong.create_publisher(joint_state, PONG_TOPIC, qos_profile(STATE))
        pong.create_subscription(joint_state, PING_TOPIC, lambda raw: echo.publish(raw),
                                 qos_profile(STATE), raw=True)
        executor.add_node(pong)
    payload = conversions.joint_state(0, "roll_yaw", (0.1, 0.2), (0.3, 0.4), (0.0, 0.0),
                                      0.0, 0.0, 0.0, 0.0).encode()
    times = []
    try:
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:  # discovery
            pub.publish(payload)
            executor.spin_once(timeout_sec=0.05)
        for _ in range(trips):
            got.clear()
            start = time.perf_counter()
            pub.publish(payload)
            while not got:
                executor.spin_once(timeout_sec=1.0)
            times.append(got[0] - start)
    finally:
        if child is not None:
            child.send_signal(2)
            child.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return np.array(times)


def summary_values(text: str) -> dict[str, float]:
    values = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2 and line.startswith("  "):
            with contextlib.suppress(ValueError):  # a text value: model, gait
                values[parts[0]] = float(parts[1])
    return values


def run_launch(args: list[str]) -> tuple[float, dict[str, float]]:
    """(wall seconds from the shell, summary values and ``cpu_s``) of one ``rrrobot launch``,
    run as the user runs it (the ``rrrobot`` executable)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run([str(Path(sys.executable).parent / "rrrobot"), "launch", "-q", *args],
                         capture_output=True, text=True, env=dict(os.environ), check=True, timeout=900)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    values = summary_values(out.stdout)
    values["cpu_s"] = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return wall, values


def launches(label: str, args: list[str], sim_seconds: float, runs: int,
             bounds: dict[str, float]) -> float:
    """Print each run and the medians; return the median real-time factor including bring-up."""
    overall, loop, bring_up = [], [], []
    for _ in range(runs):
        wall, values = run_launch(["--gait", "gait3", "--duration", f"{sim_seconds:g}", *args])
        overall.append(sim_seconds / wall)
        loop.append(values["real_time_factor"])
        bring_up.append(values.get("bring_up_s", float("nan")))
        print(f"  {label}: {wall:.2f} s from the shell = {overall[-1]:.2f}x real time; bring-up "
              f"{bring_up[-1]:.2f} s; lockstep loop {loop[-1]:.2f}x; {values['cpu_s']:.2f} s of CPU "
              f"(all processes)", flush=True)
    median_loop = statistics.median(loop)
    shares = ", ".join(f"{median_loop / bound:.0%} of the {name} bound" for name, bound in bounds.items())
    print(f"{label} (median of {runs}): {statistics.median(overall):.2f}x real time including bring-up, "
          f"bring-up {statistics.median(bring_up):.2f} s, lockstep loop {median_loop:.2f}x = {shares}",
          flush=True)
    return statistics.median(overall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ponger", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--trips", type=int, default=2000)
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--runs", type=int, default=3, help="launches per mode (3)")
    parser.add_argument("--realtime-seconds", type=float, default=60.0)
    args = parser.parse_args()
    if args.ponger:
        ponger()
        return
    lock = claim_domain()
    bounds = {}
    for name, one_process in (("two-process", False), ("one-process", True)):
        rtt = ping_pong(args.trips, one_process=one_process)
        median = float(np.median(rtt))
        bounds[name] = STEP_SECONDS / median
        print(f"anchor: ping-pong, {name}, {len(rtt)} round trips: median {median * 1e3:.3f} ms, "
              f"p99 {np.percentile(rtt, 99) * 1e3:.3f} ms -> lockstep bound at 200 Hz {bounds[name]:.1f}x",
              flush=True)
    launches("composed", [], args.sim_seconds, args.runs, bounds)
    launches("--processes", ["--processes"], args.sim_seconds, args.runs,
             {"two-process": bounds["two-process"]})
    print("targets: >= 10x including bring-up, bring-up < 1 s, loop >= 50 % of the two-process bound")

    from step_cost import measure, report

    loop, steps, timers = measure(args.sim_seconds, record=False)
    print(f"where a composed step goes (instrumented run, {steps} steps in {loop:.2f} s):")
    print("\n".join(report(loop, steps, timers)), flush=True)
    if args.realtime_seconds > 0:
        _, values = run_launch(["--gait", "gait3", "--realtime", "--duration", str(args.realtime_seconds)])
        for key in ("period_jitter_p99_ms", "watchdog_trips", "dropped_commands", "real_time_factor"):
            print(f"realtime {key}: {values[key]:g}" if key in values else f"realtime {key}: not reported")
    lock.close()


if __name__ == "__main__":
    main()
