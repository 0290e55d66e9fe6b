#!/usr/bin/env python3
"""Soak: ``rrrobot launch --realtime`` for N minutes with a ROS user's load beside it.

The load: every few seconds a short-lived client process (its own node) gets and sets
parameters of the gait controller and the simulator, as ``ros2 param get/set`` does; and an
echo subscriber (this process) listens to ``joint_states`` and ``/diagnostics``. Printed:
every process's resident memory over time (launcher, simulator, gait controller, odometry)
and its growth after the first minute; the state rate per interval against the nominal
200 Hz; watchdog trips and dropped commands from the launcher's summary and as heard on
``/diagnostics``; parameter calls made and failed. A shared machine makes the rate noisy:
read the minimum with the machine's load in mind.

``.venv/bin/python benchmarks/soak.py [--minutes 10] [--sample 10] [--param-period 3]``
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import children, claim_domain, process_name, rss_mib

PARAM_CLIENT = r"""
import sys, rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.srv import GetParameters, SetParameters
rclpy.init()
node = Node("soak_param_client")
ok = 0
for target, name, value in (("/gait_controller", "kp", 2.0), ("/simulator", "command_timeout", 0.1)):
    get = node.create_client(GetParameters, f"{target}/get_parameters")
    put = node.create_client(SetParameters, f"{target}/set_parameters")
    if not (get.wait_for_service(timeout_sec=10.0) and put.wait_for_service(timeout_sec=10.0)):
        continue
    future = get.call_async(GetParameters.Request(names=[name]))
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    reply = future.result()
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    future = put.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    done = future.result()
    ok += int(reply is not None and done is not None and done.results[0].successful)
node.destroy_node()
rclpy.try_shutdown()
sys.exit(0 if ok == 2 else 1)
"""

NOMINAL_RATE = 200.0


def summary_value(text: str, key: str) -> str:
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == key:
            return parts[1]
    return "?"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="wall minutes to run (10)")
    parser.add_argument("--sample", type=float, default=10.0, help="seconds between samples (10)")
    parser.add_argument("--param-period", type=float, default=3.0,
                        help="seconds between short-lived parameter clients (3)")
    args = parser.parse_args()
    lock = claim_domain()

    import os

    import rclpy
    from rclpy.node import Node

    from rrrobot_msgs_py import names
    from rrrobot_msgs_py.messages import DiagnosticArrayMsg
    from rrrobot_msgs_py.ros import msg_type, topic_qos

    launch = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--realtime",
                               "--gait", "gait3", "--cycles", "0", "-q"], env=dict(os.environ),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    node = Node("soak_echo")
    states = [0]
    trips: list[str] = []

    def on_diagnostics(raw: bytes) -> None:
        for status in DiagnosticArrayMsg.decode(raw).status:
            if "command watchdog" in status.name:
                trips.append(status.message)

    node.create_subscription(msg_type(names.JOINT_STATES), names.JOINT_STATES,
                             lambda raw: states.__setitem__(0, states[0] + 1),
                             topic_qos(names.JOINT_STATES), raw=True)
    node.create_subscription(msg_type(names.DIAGNOSTICS), names.DIAGNOSTICS, on_diagnostics,
                             topic_qos(names.DIAGNOSTICS), raw=True)
    deadline = time.monotonic() + 60
    while states[0] == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if states[0] == 0:
        launch.kill()
        raise SystemExit("the stack did not start: " + (launch.communicate()[0] or ""))
    start = time.monotonic()
    end = start + args.minutes * 60
    next_sample, next_param = start, start
    clients: list[subprocess.Popen[bytes]] = []
    calls = failed = 0
    memory: dict[str, list[tuple[float, float]]] = {}
    rates: list[float] = []
    last_count, last_time = states[0], start
    print(f"soak: realtime gait3 for {args.minutes:g} min, domain {os.environ['ROS_DOMAIN_ID']}", flush=True)
    while time.monotonic() < end and launch.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.02)
        now = time.monotonic()
        if now >= next_param:
            clients.append(subprocess.Popen([sys.executable, "-c", PARAM_CLIENT], env=dict(os.environ),
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            next_param = now + args.param_period
        for c in [c for c in clients if c.poll() is not None]:
            calls += 2
            failed += 2 * int(c.returncode != 0)
            clients.remove(c)
        if now >= next_sample:
            pids = {"launcher": launch.pid, **{process_name(p): p for p in children(launch.pid)}}
            for name, pid in pids.items():
                rss = rss_mib(pid)
                if rss is not None:
                    memory.setdefault(name, []).append((now - start, rss))
            if now > start:
                rates.append((states[0] - last_count) / (now - last_time))
            last_count, last_time = states[0], now
            line = "  ".join(f"{n} {m[-1][1]:.1f}" for n, m in memory.items())
            print(f"  t={now - start:6.0f} s  rate {rates[-1] if rates else 0:6.1f} Hz  RSS MiB: {line}",
                  flush=True)
            next_sample = now + args.sample
    for c in clients:
        c.wait(timeout=30)
    launch.send_signal(signal.SIGINT)
    output, _ = launch.communicate(timeout=60)
    node.destroy_node()
    rclpy.try_shutdown()
    lock.close()

    print("\nresident memory, MiB (first sample / at 1 min / last; growth after the first minute)")
    for name, samples in memory.items():
        after = [m for t, m in samples if t >= 60.0] or [samples[-1][1]]
        print(f"  {name:<16} {samples[0][1]:7.1f} {after[0]:7.1f} {samples[-1][1]:7.1f}   "
              f"{max(after) - after[0]:+.1f} (max-min after 1 min: {max(after) - min(after):.1f})")
    steady = rates[1:] or rates
    print(f"state rate, Hz (nominal {NOMINAL_RATE:g}): mean {sum(steady) / len(steady):.1f}, "
          f"min {min(steady):.1f}, max {max(steady):.1f} over {len(steady)} intervals of {args.sample:g} s")
    print(f"watchdog trips heard on /diagnostics: {len(trips)}")
    for key in ("watchdog_trips", "dropped_commands", "late_steps", "period_jitter_p99_ms",
                "period_jitter_max_ms"):
        print(f"launcher summary {key}: {summary_value(output, key)}")
    print(f"parameter calls (get+set, short-lived clients): {calls}, failed {failed}")
    print(f"launcher exit: {launch.returncode}")


if __name__ == "__main__":
    main()
