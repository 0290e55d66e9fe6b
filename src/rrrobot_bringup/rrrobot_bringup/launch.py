"""``rrrobot launch``: the whole stack as separate processes, like ``ros2 launch`` would.

The simulator, gait controller and odometry each run as their own process (the executables
``ros2 run`` starts), configured through ``--ros-args --params-file``. The launcher itself
runs a small monitor node on sim time that collects what a user would look at, stops the
stack after ``--duration`` sim seconds (or on Ctrl-C, or when a node dies) and prints the
same summary as ``rrrobot simulate``.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rrrobot_bags import BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import RunResult
from rrrobot_bringup.recorder import FLUSH_PERIOD, drain
from rrrobot_msgs_py import names
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.conversions import legs_of
from rrrobot_msgs_py.messages import (
    DiagnosticArrayMsg,
    DiagnosticStatusMsg,
    JointStateMsg,
    OdometryMsg,
)
from rrrobot_msgs_py.parameters import ROBOT_MARKERS


class LaunchError(RuntimeError):
    """The stack could not be brought up (a node did not connect, a service did not appear)."""


NODES = {
    "simulator": "rrrobot_sim.simulator_node",
    "gait_controller": "rrrobot_gaits.gait_node",
    "odometry": "rrrobot_estimator.odometry_node",
    "robot_markers": "rrrobot_bringup.marker_node",
}
NANOSECONDS = 1_000_000_000
SHUTDOWN_GRACE = 5.0


def node_parameters(config: RunConfig, realtime: bool) -> dict[str, dict[str, Any]]:
    """The parameters each process gets in its params file."""
    values = {node: dict(table) for node, table in config.values.items()}
    sim = values["simulator"]
    for table in values.values():
        if "lockstep" in table:
            table["lockstep"] = not realtime
    sim["start_paused"] = True  # the launcher starts time once every subscriber is connected
    sim["initial_leg_angles"] = list(config.initial_legs())
    # The markers draw the robot with the simulator's own dimensions.
    values["robot_markers"] = {name: sim[name] for name in ROBOT_MARKERS if name in sim}
    return values


def write_params_files(values: dict[str, dict[str, Any]], directory: Path) -> dict[str, Path]:
    files = {}
    for node, params in values.items():
        path = directory / f"{node}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False))
        files[node] = path
    return files


def node_command(node: str, params_file: Path, namespace: str, remaps: Sequence[str] = ()) -> list[str]:
    command = [sys.executable, "-m", NODES[node], "--ros-args", "--params-file", str(params_file)]
    for remap in remaps:
        command += ["-r", remap]
    if namespace:
        command += ["-r", f"__ns:={namespace}"]
    return command


def view_command(port: int, namespace: str) -> list[str]:
    command = [sys.executable, "-m", "rrrobot_bringup.cli", "view", "--port", str(port)]
    return command + (["--namespace", namespace] if namespace else [])


SAMPLE_LIMIT = 200_000
"""Stamps the monitor keeps per stream (17 min at 200 Hz); past it, every other one is
dropped and fewer are kept, so a run holds bounded memory. The summary's extremes then come
from the decimated samples."""
OPEN_ENDED_SAMPLE_LIMIT = 12_000
"""The same for a run left going until Ctrl-C (1 min at 200 Hz): its memory is flat after the
first minute (about 10 MB of samples) however long it runs."""


@dataclass
class Collected:
    """Samples keyed by stamp (ns), joined into a RunResult at the end; bounded in size."""

    states: dict[int, tuple[float, ...]] = field(default_factory=dict)
    references: dict[int, tuple[float, float]] = field(default_factory=dict)
    torques: dict[int, tuple[float, float]] = field(default_factory=dict)
    odom: dict[int, tuple[float, float]] = field(default_factory=dict)
    truth: dict[int, tuple[float, float]] = field(default_factory=dict)
    arrival: dict[int, float] = field(default_factory=dict)
    latest_ns: int = 0
    loop: dict[str, str] = field(default_factory=dict)
    warnings: dict[str, str] = field(default_factory=dict)
    malformed: dict[str, int] = field(default_factory=dict)
    step_ns: int = 5_000_000
    stride: int = 1
    peak_friction_ratio: float = float("nan")
    limit: int = SAMPLE_LIMIT
    goal_outcome: str | None = None
    goal_end_ns: int | None = None
    """When the gait controller said its goal ended (a run to a goal stops there)."""

    def keeps(self, stamp_ns: int) -> bool:
        """Whether samples at ``stamp_ns`` are kept at the current decimation."""
        return (stamp_ns // self.step_ns) % self.stride == 0

    def add(self, stream: dict[int, Any], stamp_ns: int, value: Any) -> None:
        if not self.keeps(stamp_ns):
            return
        stream[stamp_ns] = value
        if len(stream) > self.limit:
            self.stride *= 2
            for samples in (self.states, self.references, self.torques, self.odom, self.truth,
                            self.arrival):
                for stamp in [t for t in samples if not self.keeps(t)]:
                    del samples[stamp]

    def result(self, config: RunConfig, end_ns: int | None = None) -> RunResult | None:
        """Samples up to ``end_ns`` (the requested duration; time runs on briefly after it)."""
        stamps = sorted(t for t in self.states if end_ns is None or t <= end_ns)
        if not stamps:
            return None

        def column(source: Mapping[int, tuple[float, ...]], width: int) -> np.ndarray:
            return np.array([source.get(t, (np.nan,) * width) for t in stamps], dtype=float)

        state = column(self.states, 7)
        wall = self.arrival[stamps[-1]] - self.arrival[stamps[0]]
        rolling = config.simulator["model"] == "rolling"
        return RunResult(
            config=config, time=np.array(stamps, dtype=float) / NANOSECONDS,
            legs=state[:, 0:2], leg_rates=state[:, 2:4], roll=state[:, 4], yaw=state[:, 5],
            reference=column(self.references, 2), torque=column(self.torques, 2),
            odom=_forward_fill(column(self.odom, 2)), wall_seconds=wall,
            pitch=state[:, 6] if rolling else None,
            position=_forward_fill(column(self.truth, 2)) if rolling else None,
            peak_friction_ratio=self.peak_friction_ratio, goal_outcome=self.goal_outcome)


def _forward_fill(values: np.ndarray) -> np.ndarray:
    out = values.copy()
    for k in range(1, len(out)):
        if np.isnan(out[k]).any():
            out[k] = out[k - 1]
    out[np.isnan(out)] = 0.0
    return out


class Monitor:
    """A node in the launcher process that watches the stack on sim time and may record it.

    It reads what the summary needs with the stack's own decoders; a message that does not
    decode or lacks a leg is counted and reported once, never fatal.
    """

    def __init__(self, namespace: str, config: RunConfig, bag: BagWriter | None = None,
                 end_ns: int | None = None, second_odometry: str | None = None) -> None:
        from rclpy.node import Node

        from rrrobot_bringup.recorder import STACK_TOPICS, Recorder, count_matches
        from rrrobot_msgs_py.ros import msg_type, topic_qos

        self.data = Collected(step_ns=config.step_ns,
                              limit=SAMPLE_LIMIT if end_ns is not None else OPEN_ENDED_SAMPLE_LIMIT)
        # Wall time: the monitor reads sim time from the stamps (see Recorder.sim_now_ns).
        self.node = Node("rrrobot_launch_monitor", namespace=namespace or None)
        self._handlers = {
            names.resolve(names.GROUND_TRUTH, namespace): self._on_truth,
            names.resolve(names.JOINT_STATES, namespace): self._on_state,
            names.resolve(names.GAIT_REFERENCE, namespace): self._on_reference,
            names.resolve(names.JOINT_COMMANDS, namespace): self._on_command,
            names.resolve(names.ODOM, namespace): self._on_odom,
            names.DIAGNOSTICS: self._on_diagnostics,
        }
        self.recorder = None
        self.matched: dict[str, int] = {}
        """Publishers each of the monitor's subscriptions is matched with (resolved topics)."""
        # Only the rolling model has a position to publish as ground truth.
        extra: tuple[str, ...] = (names.GROUND_TRUTH,) if config.simulator["model"] == "rolling" else ()
        if second_odometry is not None:
            extra += (names.SECOND_ODOM[second_odometry],)
        if bag is not None:
            self.recorder = Recorder(self.node, bag, STACK_TOPICS + extra, namespace,
                                     on_message=self.handle, announce=False, end_ns=end_ns)
            self.matched = self.recorder.matched
        else:
            # Only what the summary needs: every extra stream costs the lockstep loop CPU.
            for topic in SUMMARY_TOPICS + extra:
                resolved = names.resolve(topic, namespace)
                self.node.create_subscription(msg_type(topic), resolved,
                                              functools.partial(self.handle, resolved),
                                              topic_qos(topic), raw=True,
                                              event_callbacks=count_matches(self.matched, resolved))

    def handle(self, topic: str, raw: bytes) -> None:
        handler = self._handlers.get(topic)
        if handler is None:
            return
        try:
            handler(raw)
        except (CdrError, KeyError, IndexError, ValueError) as exc:
            count = self.data.malformed.get(topic, 0) + 1
            self.data.malformed[topic] = count
            if count == 1:
                self.data.warnings[f"monitor: {topic}"] = f"skipped a message it cannot read ({exc})"

    def _on_state(self, raw: bytes) -> None:
        data = self.data
        msg = JointStateMsg.decode(raw)
        pos = msg.by_name("position")
        data.add(data.states, msg.stamp_ns, (*legs_of(msg, "position"), *legs_of(msg, "velocity"),
                                             *(pos.get(joint, 0.0) for joint in
                                               (names.ROLL_JOINT, names.YAW_JOINT, names.PITCH_JOINT))))
        if data.keeps(msg.stamp_ns):
            data.arrival.setdefault(msg.stamp_ns, time.perf_counter())
        data.latest_ns = max(data.latest_ns, msg.stamp_ns)

    def _on_reference(self, raw: bytes) -> None:
        msg = JointStateMsg.decode(raw)
        self.data.add(self.data.references, msg.stamp_ns, legs_of(msg, "position"))

    def _on_command(self, raw: bytes) -> None:
        msg = JointStateMsg.decode(raw)
        self.data.add(self.data.torques, msg.stamp_ns, legs_of(msg, "effort"))

    def _on_diagnostics(self, raw: bytes) -> None:
        diagnostics = DiagnosticArrayMsg.decode(raw)
        for status in diagnostics.status:
            if status.name.endswith("simulator: realtime loop"):
                self.data.loop = dict(status.values)
            elif status.name.endswith("simulator: contact"):
                self.data.peak_friction_ratio = float(dict(status.values)["peak_friction_ratio"])
            elif status.name.endswith("gait_controller: goal"):
                self.data.goal_outcome = status.message
                self.data.goal_end_ns = diagnostics.stamp_ns
            elif status.level >= DiagnosticStatusMsg.WARN:
                self.data.warnings[status.name] = status.message

    def _on_truth(self, raw: bytes) -> None:
        msg = OdometryMsg.decode(raw)
        self.data.add(self.data.truth, msg.stamp_ns, (msg.position[0], msg.position[1]))

    def _on_odom(self, raw: bytes) -> None:
        msg = OdometryMsg.decode(raw)
        self.data.add(self.data.odom, msg.stamp_ns, (msg.position[0], msg.position[1]))


SUMMARY_TOPICS = (names.JOINT_STATES, names.GAIT_REFERENCE, names.ODOM, names.DIAGNOSTICS)
"""What the monitor reads when it does not record."""


@dataclass
class LaunchOutcome:
    result: RunResult | None
    reason: str
    exit_codes: dict[str, int | None]
    loop: dict[str, str]
    warnings: dict[str, str]


def launch(
    config: RunConfig,
    *,
    duration: float | None,
    realtime: bool = False,
    namespace: str = "",
    progress: Callable[[float, float], None] | None = None,
    log_dir: Path | None = None,
    bag: BagWriter | None = None,
    view_port: int | None = None,
    second_odometry: str | None = None,
) -> LaunchOutcome:
    """Run the stack until ``duration`` sim seconds (None: until Ctrl-C) and collect a summary;
    with ``view_port``, also ``rrrobot view`` on that port.

    ``second_odometry`` (a method) starts a second odometry node, ``odometry_METHOD``, with
    that method and otherwise the same parameters, publishing on ``names.SECOND_ODOM``.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rrrobot_msgs_py.ros import PARENT_ENV, StopRequest, make_executor

    values = node_parameters(config, realtime)
    with tempfile.TemporaryDirectory(prefix="rrrobot-launch-") as tmp:
        commands = {}
        if second_odometry is not None:
            values[f"odometry_{second_odometry}"] = {**values["odometry"], "method": second_odometry}
        files = write_params_files(values, Path(tmp))
        for node in ("odometry", "gait_controller", "robot_markers", "simulator"):
            commands[node] = node_command(node, files[node], namespace)
        if second_odometry is not None:
            second = f"odometry_{second_odometry}"
            commands[second] = node_command("odometry", files[second], namespace, (
                f"__node:={second}", f"{names.ODOM}:={names.SECOND_ODOM[second_odometry]}"))
        logs = log_dir or Path(tmp)
        logs.mkdir(parents=True, exist_ok=True)
        # Not sys.argv: rcl would read the command line's `-p gait:=gait2` as a remap rule of
        # the launcher's own topics (and warn that the syntax is deprecated).
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        end_ns = None if duration is None else round(duration * NANOSECONDS)
        monitor = Monitor(namespace, config, bag, end_ns, second_odometry)
        executor = make_executor()
        executor.add_node(monitor.node)
        processes: dict[str, subprocess.Popen[bytes]] = {}
        reason = "finished"
        stop = StopRequest()
        previous = (signal.signal(signal.SIGINT, stop), signal.signal(signal.SIGTERM, stop))
        try:
            for node, command in commands.items():
                log = (logs / f"{node}.log").open("wb")
                # Own sessions keep a terminal's Ctrl-C from reaching the nodes before the
                # launcher stops them in order; PARENT_ENV makes each die with the launcher.
                processes[node] = subprocess.Popen(
                    command, stdout=log, stderr=subprocess.STDOUT,
                    env={**os.environ, PARENT_ENV: str(os.getpid())}, start_new_session=True)
            if view_port is not None:
                log = (logs / "view.log").open("wb")
                processes["view"] = subprocess.Popen(
                    view_command(view_port, namespace), stdout=log, stderr=subprocess.STDOUT,
                    env={**os.environ, PARENT_ENV: str(os.getpid())}, start_new_session=True)
            _start_when_connected(monitor, executor, namespace, bag is not None, processes, stop,
                                  ground_truth=config.simulator["model"] == "rolling",
                                  second_odometry=second_odometry)
            last_flush = time.monotonic()
            while not stop.requested:
                executor.spin_once(timeout_sec=0.05)
                if bag is not None and time.monotonic() - last_flush >= FLUSH_PERIOD:
                    bag.flush()  # after a SIGKILL every complete chunk is on disk
                    last_flush = time.monotonic()
                if progress is not None and duration:
                    progress(monitor.data.latest_ns / NANOSECONDS, duration)
                if end_ns is None and monitor.data.goal_end_ns is not None:
                    end_ns = monitor.data.goal_end_ns  # a run to a goal ends with it
                if end_ns is not None and monitor.data.latest_ns >= end_ns:
                    # Stop time, then let the last answers and statistics arrive.
                    set_paused(monitor.node, executor, namespace, True, stop)
                    _spin_for(executor, DRAIN)
                    if monitor.recorder is not None:
                        # A recorder behind the stack (a loaded machine) still has the tail of
                        # the run in its queues: take it before the writers go away.
                        _wait_for_tail(executor, monitor.recorder, end_ns, namespace)
                        drain(executor, monitor.recorder)
                    break
                if monitor.recorder is not None and monitor.recorder.failure is not None:
                    reason = f"recording stopped: {monitor.recorder.failure}"
                    break
                dead = [n for n, p in processes.items() if p.poll() is not None]
                if dead:
                    reason = f"{', '.join(dead)} exited early (see {logs}/{dead[0]}.log)"
                    break
            if stop.requested:
                reason = "interrupted"
        finally:
            signal.signal(signal.SIGINT, previous[0])
            signal.signal(signal.SIGTERM, previous[1])
            exit_codes = _stop(processes)
            executor.shutdown()
            monitor.node.destroy_node()
            rclpy.try_shutdown()
    return LaunchOutcome(monitor.data.result(config, end_ns), reason, exit_codes, monitor.data.loop,
                         monitor.data.warnings)


CONNECT_TIMEOUT = 30.0
DRAIN = 0.5
"""Seconds of listening after time stopped, for messages still on their way."""
MATCH_SETTLE = 0.3
"""Seconds between seeing every endpoint in the graph and starting time: matching the
endpoints of a discovered pair takes a little longer than discovering them."""


def _start_when_connected(monitor: Monitor, executor: Any, namespace: str, recording: bool,
                          processes: dict[str, subprocess.Popen[bytes]], stop: Any, *,
                          ground_truth: bool = False, second_odometry: str | None = None) -> None:
    """Wait until every node's publishers and subscriptions are in the graph and the monitor's
    own subscriptions are matched with their publishers, then unpause: the first sample of
    every stream then reaches every reader."""
    node = monitor.node
    r = functools.partial(names.resolve, namespace=namespace)
    # The nodes' own subscriptions (/clock: the controller's and the odometry's sim time),
    # plus the monitor's (/imu, /joint_commands and /clock only when recording).
    # The marker node reads joint_states and odom too, and its markers are recorded from t = 0.
    needed_subscribers = {r(names.JOINT_STATES): 3, r(names.IMU): 1 + int(recording),
                          r(names.JOINT_COMMANDS): 1 + int(recording), names.CLOCK: 2 + int(recording),
                          r(names.GAIT_REFERENCE): 1, r(names.ODOM): 2}
    needed_publishers = {r(names.JOINT_STATES): 1, r(names.IMU): 1, r(names.JOINT_COMMANDS): 1,
                         r(names.GAIT_REFERENCE): 1, r(names.ODOM): 1, names.CLOCK: 1,
                         r(names.ROBOT_MARKERS): 1}
    if ground_truth:  # the simulator's; the monitor's and the marker node's subscriptions
        needed_subscribers[r(names.GROUND_TRUTH)] = 2
        needed_publishers[r(names.GROUND_TRUTH)] = 1
    if second_odometry is not None:  # its imu and clock subscriptions, its odom, the recorder's
        needed_subscribers[r(names.IMU)] += 1
        needed_subscribers[names.CLOCK] += 1
        needed_publishers[r(names.SECOND_ODOM[second_odometry])] = 1
        if recording:
            needed_subscribers[r(names.SECOND_ODOM[second_odometry])] = 1
    deadline = time.monotonic() + CONNECT_TIMEOUT
    while not stop.requested:
        executor.spin_once(timeout_sec=0.05)
        missing = [f"{n} subscriber(s) of {t}" for t, n in needed_subscribers.items()
                   if node.count_subscribers(t) < n]
        missing += [f"{n} publisher(s) of {t}" for t, n in needed_publishers.items()
                    if node.count_publishers(t) < n]
        missing += [f"the monitor's match with {t}" for t in needed_publishers
                    if t in monitor.matched and monitor.matched[t] < needed_publishers[t]]
        if not missing:
            break
        if any(p.poll() is not None for p in processes.values()):
            return  # the caller reports the dead node
        if time.monotonic() > deadline:
            raise LaunchError(f"the stack did not connect within {CONNECT_TIMEOUT:.0f} s: "
                               f"missing {', '.join(missing)}")
    _spin_for(executor, MATCH_SETTLE)
    set_paused(node, executor, namespace, False, stop)


PER_STEP_TOPICS = (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS,
                   names.GAIT_REFERENCE, names.ODOM, names.GROUND_TRUTH)
"""Streams with a sample at (nearly) every step: a recording is complete when each reached the end."""
TAIL_LIMIT = 10.0
TAIL_SLACK_NS = 100_000_000
"""A stream published below the step rate (odom at its own rate) may end this much early."""


def _wait_for_tail(executor: Any, recorder: Any, end_ns: int, namespace: str) -> None:
    """Spin until every per-step stream the recorder has seen reached ``end_ns`` (bounded)."""
    topics = [t for t in (names.resolve(t, namespace) for t in PER_STEP_TOPICS)
              if recorder.received.get(t)]
    deadline = time.monotonic() + TAIL_LIMIT
    while time.monotonic() < deadline and any(
            recorder.latest_ns.get(t, -1) < end_ns - TAIL_SLACK_NS for t in topics):
        executor.spin_once(timeout_sec=0.05)


def _spin_for(executor: Any, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def set_paused(node: Any, executor: Any, namespace: str, paused: bool, stop: Any) -> None:
    """Call the simulator's ~/pause service and wait for the answer."""
    from std_srvs.srv import SetBool

    client = node.create_client(SetBool, f"{namespace}/simulator/pause")
    deadline = time.monotonic() + CONNECT_TIMEOUT
    while not client.service_is_ready() and not stop.requested:
        if time.monotonic() > deadline:
            raise LaunchError("the simulator's pause service did not appear")
        executor.spin_once(timeout_sec=0.05)
    future = client.call_async(SetBool.Request(data=paused))
    while not future.done() and not stop.requested and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    node.destroy_client(client)


def _stop(processes: dict[str, subprocess.Popen[bytes]]) -> dict[str, int | None]:
    """SIGINT every node (the gait controller then sends a zero command), then wait, then kill."""
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + SHUTDOWN_GRACE
    codes: dict[str, int | None] = {}
    for name, process in processes.items():
        try:
            codes[name] = process.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            codes[name] = process.wait()
    return codes
