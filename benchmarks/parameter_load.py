#!/usr/bin/env python3
"""Parameter calls as ros2cli makes them, against ``rrrobot launch --realtime``: watchdog trips.

Each call is what one ``ros2 param get/set`` does: a new process with its own context and
node, which discovers the graph, waits for the target's parameter service, calls
get_parameters or set_parameters once, and leaves. The calls alternate between the simulator
and the gait controller, get and set, one after the other for the whole run. The launcher's
summary then gives the simulator's watchdog trips and period jitter.

``--load`` picks what the helper processes do, to find where a stall comes from:
``call`` (the real thing), ``node`` (start a context and node, discover, leave: no call),
``cpu`` (a Python process that imports rclpy and burns the same CPU, no DDS at all), and
``--child-nice`` runs them at a lower priority.

Run: ``.venv/bin/python benchmarks/parameter_load.py [--calls 10] [--seconds 30] [--load call]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CALLS = (
    ("get", "/simulator", "publish_rate"),
    ("set", "/gait_controller", "kp"),
    ("get", "/gait_controller", "gait"),
    ("set", "/simulator", "roll_damping"),
)


def one_call(kind: str, node_name: str, parameter: str, load: str) -> None:
    """Child process: one ros2cli-style parameter call (or its stand-in for ``load``)."""
    import rclpy
    from rclpy.node import Node

    if load == "cpu":
        end = time.monotonic() + 0.4
        while time.monotonic() < end:
            pass
        return
    phase("imported")
    rclpy.init()
    node = Node(f"_ros2cli_{os.getpid()}")
    phase("node up")
    try:
        if load == "node":
            deadline = time.monotonic() + 5
            while node_name.lstrip("/") not in node.get_node_names() and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            return
        from rcl_interfaces.srv import GetParameters, SetParameters
        from rclpy.parameter import Parameter

        if kind == "get":
            client = node.create_client(GetParameters, f"{node_name}/get_parameters")
            request = GetParameters.Request(names=[parameter])
        else:
            client = node.create_client(SetParameters, f"{node_name}/set_parameters")
            value = 2.0 if parameter == "kp" else 0.0
            request = SetParameters.Request(
                parameters=[Parameter(parameter, Parameter.Type.DOUBLE, value).to_parameter_msg()])
        if not client.wait_for_service(timeout_sec=5.0):
            print(f"{node_name} has no parameter service", file=sys.stderr)
            return
        phase("service found")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
        phase("answered")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        phase("left")


def phase(name: str) -> None:
    """A child's progress, for the parent to line the simulator's stalls up with."""
    print(f"PHASE {time.time():.3f} {name}", flush=True)


def stack_processes(launcher: int) -> dict[str, int]:
    """The launcher's node processes (its own children, by the module each runs)."""
    found = {}
    for task in Path(f"/proc/{launcher}/task").iterdir():
        for child in (task / "children").read_text().split():
            module = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")[2].decode()
            found[module.rsplit(".", 1)[-1]] = int(child)
    return found


def cpu_seconds(pids: dict[str, int]) -> dict[str, float]:
    """User plus system CPU time each process has used so far, s."""
    ticks = os.sysconf("SC_CLK_TCK")
    out = {}
    for name, pid in pids.items():
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        out[name] = (int(fields[11]) + int(fields[12])) / ticks
    return out


def summary_value(text: str, key: str) -> float | None:
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == key:
            return float(parts[1])
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--calls", type=int, default=10, help="parameter calls, one after the other")
    parser.add_argument("--seconds", type=float, default=30.0, help="realtime run length (sim s)")
    parser.add_argument("--load", choices=("call", "node", "cpu", "none"), default="call")
    parser.add_argument("--child-nice", type=int, default=0,
                        help="run the helper processes at this niceness (is the stall CPU contention?)")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "99")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.child:
        one_call(*args.child, load=args.load)
        return
    logs = Path(tempfile.mkdtemp(prefix="rrrobot-parameter-load-"))
    launch = subprocess.Popen(
        [sys.executable, "-m", "rrrobot_bringup.cli", "launch", "-q", "--realtime", "--gait", "gait3",
         "--duration", str(args.seconds), "--log-dir", str(logs)], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    assert launch.stdout is not None
    print(launch.stdout.readline().strip())  # the launcher's first line: the stack is starting
    time.sleep(5.0)  # let the stack connect and time start before the load begins
    stack = stack_processes(launch.pid)
    idle_wall, idle_cpu = time.monotonic(), cpu_seconds(stack)
    time.sleep(3.0)  # the stack's own CPU rate, to subtract from what each call costs it
    idle_rate = {name: (cpu - idle_cpu[name]) / (time.monotonic() - idle_wall) for name, cpu in
                 cpu_seconds(stack).items()}
    done = 0
    started = time.monotonic()
    phases: list[tuple[float, str]] = []
    extra = dict.fromkeys(stack, 0.0)
    while done < args.calls and launch.poll() is None and args.load != "none":
        kind, node_name, parameter = CALLS[done % len(CALLS)]
        phases.append((time.time(), f"call {done}: start"))
        before_wall, before = time.monotonic(), cpu_seconds(stack)
        out = subprocess.run(["nice", "-n", str(args.child_nice), sys.executable, __file__, "--load",
                              args.load, "--child", kind, node_name, parameter], env=dict(os.environ),
                             check=False, timeout=60, capture_output=True, text=True).stdout
        after, span = cpu_seconds(stack), time.monotonic() - before_wall
        for name in stack:
            extra[name] += after[name] - before[name] - idle_rate[name] * span
        phases += [(float(line.split()[1]), f"call {done}: {line.split(maxsplit=2)[2]}")
                   for line in out.splitlines() if line.startswith("PHASE ")]
        phases.append((time.time(), f"call {done}: process gone"))
        done += 1
    elapsed = time.monotonic() - started
    text = launch.communicate(timeout=args.seconds + 120)[0]
    print(f"load {args.load}: {done} calls in {elapsed:.1f} s")
    for name in stack:
        print(f"  {name}: CPU {idle_rate[name] * 1e3:.0f} ms/s idle, "
              f"{extra[name] / max(done, 1) * 1e3:+.1f} ms per call beyond that")
    for line in (logs / "simulator.log").read_text().splitlines():
        if "command watchdog" in line:
            stamp = float(line.split("[")[2].rstrip("] "))
            before = [p for p in phases if p[0] <= stamp]
            last = f"{before[-1][1]} {stamp - before[-1][0]:.3f} s before" if before else "before any call"
            print(f"  trip at {stamp:.3f}: {line.split(']: ', 1)[1]} -- after {last}")
    for key in ("watchdog_trips", "period_jitter_p99_ms", "period_jitter_max_ms", "dropped_commands",
                "late_steps"):
        print(f"  {key}: {summary_value(text, key)}")
    if launch.returncode != 0:
        print(text)


if __name__ == "__main__":
    main()
