#!/usr/bin/env python3
"""Faults mid-run: each node SIGKILLed and restarted, the recorder SIGKILLed, a full disk.

For each of realtime and lockstep, the three nodes are started as ``rrrobot launch`` would
(simulator, gait controller running Gait 3, odometry); once control runs, one node is killed
with SIGKILL, then started again. Printed per case: what the others did meanwhile (realtime:
how long until the simulator applied zero torque; lockstep: whether time waited) and how
long after the restart control (non-zero torque answering the current state) and odometry
resumed. Then the recorder is SIGKILLed mid-run (the bag is read back: recovered messages),
and ``rrrobot record`` runs under a 200 kB file-size limit (its one-line error, what is
readable). Last, the realtime simulator's state rate alone and under a 1 kHz flood of
malformed commands. The test twins of these checks are in tests/test_robustness.py.

``.venv/bin/python benchmarks/faults.py``
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import claim_domain

NODES = {"simulator": "rrrobot_sim.simulator_node", "gait_controller": "rrrobot_gaits.gait_node",
         "odometry": "rrrobot_estimator.odometry_node"}


class Watch:
    """An outside node that hears joint_states and odom."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.node import Node

        from rrrobot_msgs_py import names
        from rrrobot_msgs_py.messages import JointStateMsg, OdometryMsg
        from rrrobot_msgs_py.ros import msg_type, topic_qos

        rclpy.init()
        self.rclpy = rclpy
        self.node = Node("faults_watch")
        self.states: list[tuple[float, int, float]] = []  # wall, stamp, |effort leg 1|
        self.odom: list[tuple[float, int]] = []
        self.node.create_subscription(
            msg_type(names.JOINT_STATES), names.JOINT_STATES,
            lambda raw: self.states.append((time.monotonic(), (m := JointStateMsg.decode(raw)).stamp_ns,
                                            abs(m.effort[0]))), topic_qos(names.JOINT_STATES), raw=True)
        self.node.create_subscription(
            msg_type(names.ODOM), names.ODOM,
            lambda raw: self.odom.append((time.monotonic(), OdometryMsg.decode(raw).stamp_ns)),
            topic_qos(names.ODOM), raw=True)

    def until(self, condition: Callable[[], bool], timeout: float = 30.0) -> float | None:
        start = time.monotonic()
        while time.monotonic() - start < timeout:
            if condition():
                return time.monotonic() - start
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
        return None

    def spin(self, seconds: float) -> None:
        self.until(lambda: False, seconds)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def start(node: str, lockstep: bool, logs: Path) -> subprocess.Popen[bytes]:
    args = {"simulator": ["-p", f"lockstep:={str(lockstep).lower()}", "-p", "command_timeout:=0.05"],
            "gait_controller": ["-p", "gait:=gait3"], "odometry": []}[node]
    return subprocess.Popen([sys.executable, "-m", NODES[node], "--ros-args", *args], env=dict(os.environ),
                            stdout=(logs / f"{node}.log").open("ab"), stderr=subprocess.STDOUT)


def fmt(seconds: float | None) -> str:
    return "never (30 s)" if seconds is None else f"{seconds:.2f} s"


def node_case(watch: Watch, lockstep: bool, victim: str, logs: Path) -> None:
    procs = {n: start(n, lockstep, logs) for n in ("odometry", "gait_controller", "simulator")}
    watch.states.clear()
    watch.odom.clear()
    mode = "lockstep" if lockstep else "realtime"
    try:
        if watch.until(lambda: len(watch.states) > 200 and watch.states[-1][2] > 1e-3, 60) is None:
            print(f"  {mode:<8} {victim:<15} the stack did not start")
            return
        procs[victim].kill()
        procs[victim].wait()
        killed_at = time.monotonic()
        if victim == "gait_controller" and not lockstep:
            zero = watch.until(lambda: watch.states[-1][0] > killed_at and watch.states[-1][2] == 0.0, 10)
            meanwhile = f"zero torque after {fmt(zero)}"
        else:
            watch.spin(1.0)  # what was on its way has arrived (this process may lag under load)
            count, stamp = len(watch.states), watch.states[-1][1]
            watch.spin(1.0)
            new = watch.states[count:]
            if victim == "gait_controller":
                meanwhile = "time waited" if all(s[1] <= stamp for s in new) else "time ran on!"
            elif victim == "simulator":
                meanwhile = "states stopped" if not new else "states went on!"
            else:
                meanwhile = "control went on" if new and new[-1][2] > 1e-3 else "control stopped!"
        restarted = time.monotonic()
        count = len(watch.states)
        procs[victim] = start(victim, lockstep, logs)
        control = watch.until(lambda: len(watch.states) > count + 100 and watch.states[-1][0] > restarted
                              and watch.states[-1][2] > 1e-3)
        odom = watch.until(lambda: bool(watch.odom) and watch.odom[-1][0] > restarted + (control or 0))
        print(f"  {mode:<8} {victim:<15} {meanwhile:<26} restarted: control after {fmt(control)} "
              f"(process start included), odom {fmt(odom)} after that")
    finally:
        for process in procs.values():
            process.send_signal(signal.SIGINT)
        for process in procs.values():
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()


def recorder_cases(watch: Watch, logs: Path) -> None:
    from rrrobot_bags import BagReader

    procs = {n: start(n, False, logs) for n in ("odometry", "gait_controller", "simulator")}
    try:
        watch.until(lambda: len(watch.states) > 100)
        bag = logs / "killed.mcap"
        recorder = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "record", "-o", str(bag)],
                                    env=dict(os.environ), stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
        watch.until(lambda: bag.exists() and bag.stat().st_size > 300_000, 60)
        recorder.kill()
        recorder.wait()
        info = BagReader(bag).info
        states = info.topics["/joint_states"].count if "/joint_states" in info.topics else 0
        print(f"  recorder SIGKILLed past 300 kB: {info.size_bytes} B on disk, truncated {info.truncated}, "
              f"{info.message_count} messages recovered ({states} joint_states), "
              f"{info.recovered_bytes} of {info.damaged_bytes} B read")
        full = logs / "full.mcap"

        def limit() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

        done = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "record", "-o", str(full)],
                              env=dict(os.environ), capture_output=True, text=True, timeout=120, check=False,
                              preexec_fn=limit)
        errors = [line for line in done.stderr.splitlines() if not line.startswith("[INFO]")]
        info = BagReader(full).info
        print(f"  record under a 200 kB file-size limit: exit {done.returncode}, "
              f"{len(errors)} error line(s):")
        for line in errors:
            print(f"    {line}")
        print(f"    readable: {info.message_count} messages, truncated {info.truncated}")
    finally:
        for process in procs.values():
            process.send_signal(signal.SIGINT)
            process.wait(timeout=10)


def flood_case(watch: Watch, logs: Path) -> None:
    """The realtime simulator's state rate for 5 s alone, then for 5 s under a 1 kHz flood of
    malformed joint_commands (the test twin asserts a loose bound)."""
    from rrrobot_msgs_py import names
    from rrrobot_msgs_py.messages import JointStateMsg
    from rrrobot_msgs_py.ros import msg_type, topic_qos

    bad = (b"\x00\x01\x00\x00\x05", JointStateMsg(0, ("leg1_joint",), effort=(0.1,)).encode(),
           JointStateMsg(0, ("leg1_joint", "leg2_joint"), effort=(float("nan"), 0.0)).encode())
    pub = watch.node.create_publisher(msg_type(names.JOINT_COMMANDS), names.JOINT_COMMANDS,
                                      topic_qos(names.JOINT_COMMANDS))
    sim = start("simulator", False, logs)
    try:
        watch.until(lambda: len(watch.states) > 50 and watch.states[-1][1] < 2_000_000_000, 60)
        watch.spin(1.0)  # states of the previous cases' simulators still on their way arrive now
        for label, rate in (("alone", 0.0), ("under a 1 kHz flood", 1000.0)):
            first, begin, sent = len(watch.states), time.monotonic(), 0
            while (now := time.monotonic()) < begin + 5.0:
                while rate and sent < (now - begin) * rate:
                    pub.publish(bad[sent % len(bad)])
                    sent += 1
                watch.rclpy.spin_once(watch.node, timeout_sec=0.0005)
            states = watch.states[first:]
            sim_rate = (states[-1][1] - states[0][1]) / 1e9 / (states[-1][0] - states[0][0])
            print(f"  realtime simulator {label:<20} {len(states) / 5.0:6.1f} states/s (nominal 200), "
                  f"sim time {sim_rate:.3f} s per wall s, {sent} malformed commands sent")
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=10)


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood-only", action="store_true", help="only the flood case")
    args = parser.parse_args()
    lock = claim_domain()
    logs = Path(tempfile.mkdtemp(prefix="rrrobot-faults-"))
    watch = Watch()
    print(f"faults: node logs in {logs}")
    try:
        if not args.flood_only:
            for lockstep in (False, True):
                for victim in ("gait_controller", "simulator", "odometry"):
                    node_case(watch, lockstep, victim, logs)
            recorder_cases(watch, logs)
        flood_case(watch, logs)
    finally:
        watch.close()
        lock.close()


if __name__ == "__main__":
    main()
