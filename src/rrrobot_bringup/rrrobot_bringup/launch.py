"""``rrrobot launch``: the whole stack, composed in one process or as separate processes.

By default the simulator, gait controller, odometry and robot markers are composed in the
launcher's own process, as a ROS 2 component container does: one context, the nodes' own
classes, each configured by its own ``--ros-args --params-file`` (and remaps), one executor.
The nodes still talk over DDS exactly as they would across processes (the same topics, QoS and
bytes); what composition saves is a Python start-up and a DDS participant per node, discovery
between them, and a process switch per message. With ``processes=True`` (``--processes``) each
node runs as its own process instead (the executables ``ros2 run`` starts), each dying with
the launcher. Either way the launcher runs a small monitor node on sim time that collects what
a user would look at, stops the stack after ``--duration`` sim seconds (or on Ctrl-C, or when a
node dies) and prints the same summary as ``rrrobot simulate``.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rrrobot_bags import BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import RunResult
from rrrobot_bringup.recorder import DRAIN_QUIET, FLUSH_PERIOD, drain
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
    "simulator": "rrrobot_sim.simulator_node:SimulatorNode",
    "gait_controller": "rrrobot_gaits.gait_node:GaitControllerNode",
    "odometry": "rrrobot_estimator.odometry_node:OdometryNode",
    "robot_markers": "rrrobot_bringup.marker_node:MarkerNode",
}
"""Each node of the stack: the module ``python -m`` runs (its ``main``) and the class it spins."""
START_ORDER = ("odometry", "gait_controller", "robot_markers", "simulator")
"""The simulator last: its readers exist by the time its first state could go out."""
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


@dataclass(frozen=True)
class NodeLaunch:
    """One node to start: ``kind`` (a key of NODES) and its own ROS arguments."""

    kind: str
    ros_args: tuple[str, ...]


def ros_arguments(params_file: Path, namespace: str, remaps: Sequence[str] = ()) -> tuple[str, ...]:
    """A node's ``--ros-args``: its params file, remaps, namespace."""
    args = ["--ros-args", "--params-file", str(params_file)]
    for remap in remaps:
        args += ["-r", remap]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    return tuple(args)


def node_command(node: NodeLaunch) -> list[str]:
    """The command of a node run as its own process."""
    return [sys.executable, "-m", NODES[node.kind].split(":")[0], *node.ros_args]


def node_class(kind: str) -> Any:
    """The node class of ``kind``, imported on first use."""
    import importlib

    module, name = NODES[kind].split(":")
    return getattr(importlib.import_module(module), name)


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
    first_state_time: float | None = None
    """Wall time (``time.time()``) the first state arrived."""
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
                 end_ns: int | None = None, second_odometry: str | None = None, *,
                 local: bool = False) -> None:
        """``local``: the nodes run in this process; the streams of LOCAL_TOPICS are taken
        straight from their publishers (:func:`rrrobot_msgs_py.ros.add_local_reader`)."""
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rclpy.task import Future

        from rrrobot_bringup.recorder import STACK_TOPICS, Recorder, count_matches
        from rrrobot_msgs_py.ros import add_local_reader, msg_type, topic_qos

        self.end_ns = end_ns
        self.reached_end = False
        """True once a state stamped ``end_ns`` or later arrived."""
        self.wake = Future()
        """What the launcher's spin waits for: done every POLL_PERIOD and at the end."""
        self.data = Collected(step_ns=config.step_ns,
                              limit=SAMPLE_LIMIT if end_ns is not None else OPEN_ENDED_SAMPLE_LIMIT)
        # Wall time: the monitor reads sim time from the stamps (see Recorder.sim_now_ns).
        self.node = Node("rrrobot_launch_monitor", namespace=namespace or None)
        self.node.create_timer(POLL_PERIOD, self.wake_up, clock=Clock(clock_type=ClockType.STEADY_TIME))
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
        local_topics = LOCAL_TOPICS if local else ()
        topics = STACK_TOPICS + extra if bag is not None else SUMMARY_TOPICS + extra
        self.dds_topics = {names.resolve(t, namespace) for t in topics if t not in local_topics}
        """The monitor's subscriptions over DDS (resolved), each a reader the stack must see."""
        self._local: list[tuple[str, Callable[[bytes], None]]] = []
        if bag is not None:
            self.recorder = Recorder(self.node, bag, topics, namespace, on_message=self.handle,
                                     announce=False, end_ns=end_ns, local=local_topics)
            self.matched = self.recorder.matched
            return
        # Only what the summary needs: every extra stream costs the lockstep loop CPU.
        for topic in topics:
            resolved = names.resolve(topic, namespace)
            reader = functools.partial(self.handle, resolved)
            if resolved in self.dds_topics:
                self.node.create_subscription(msg_type(topic), resolved, reader, topic_qos(topic),
                                              raw=True,
                                              event_callbacks=count_matches(self.matched, resolved))
            else:
                add_local_reader(resolved, reader)
                self._local.append((resolved, reader))

    def wake_up(self) -> None:
        if not self.wake.done():
            self.wake.set_result(True)

    def close(self) -> None:
        """Stop taking samples from this process's publishers."""
        from rrrobot_msgs_py.ros import remove_local_reader

        for topic, reader in self._local:
            remove_local_reader(topic, reader)
        if self.recorder is not None:
            self.recorder.close()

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
        if data.first_state_time is None:
            data.first_state_time = time.time()
        data.latest_ns = max(data.latest_ns, msg.stamp_ns)
        if self.end_ns is not None and data.latest_ns >= self.end_ns:
            self.reached_end = True
            self.wake_up()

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
LOCAL_TOPICS = (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS, names.GAIT_REFERENCE,
                names.ODOM, names.GROUND_TRUTH, names.ROBOT_MARKERS, *names.SECOND_ODOM.values())
"""What the composed stack's monitor and recorder take straight from the nodes' publishers:
the streams only the stack's own nodes publish, nearly one sample per step each (in lockstep,
a DDS delivery per sample is most of what recording would cost). /diagnostics, gait and
leg_targets, which outside nodes publish too, come over DDS."""


@dataclass
class LaunchOutcome:
    result: RunResult | None
    reason: str
    exit_codes: dict[str, int | None]
    loop: dict[str, str]
    warnings: dict[str, str]
    first_state_time: float | None = None
    """Wall time (``time.time()``) the monitor received the first state: sim time started."""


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
    processes: bool = False,
) -> LaunchOutcome:
    """Run the stack until ``duration`` sim seconds (None: until Ctrl-C) and collect a summary;
    with ``view_port``, also ``rrrobot view`` on that port (always a process of its own).

    ``second_odometry`` (a method) starts a second odometry node, ``odometry_METHOD``, with
    that method and otherwise the same parameters, publishing on ``names.SECOND_ODOM``.
    ``processes`` runs every node as its own process instead of composing them in this one.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    from rrrobot_msgs_py.ros import StopRequest

    values = node_parameters(config, realtime)
    with tempfile.TemporaryDirectory(prefix="rrrobot-launch-") as tmp:
        if second_odometry is not None:
            values[f"odometry_{second_odometry}"] = {**values["odometry"], "method": second_odometry}
        files = write_params_files(values, Path(tmp))
        nodes = {node: NodeLaunch(node, ros_arguments(files[node], namespace)) for node in START_ORDER}
        if second_odometry is not None:
            second = f"odometry_{second_odometry}"
            nodes[second] = NodeLaunch("odometry", ros_arguments(files[second], namespace, (
                f"__node:={second}", f"{names.ODOM}:={names.SECOND_ODOM[second_odometry]}")))
        logs = log_dir or Path(tmp)
        logs.mkdir(parents=True, exist_ok=True)
        # Not sys.argv: rcl would read the command line's `-p gait:=gait2` as a remap rule of
        # the launcher's own topics (and warn that the syntax is deprecated).
        rclpy.init(args=[] if processes else composed_logging(logs),
                   signal_handler_options=SignalHandlerOptions.NO)
        end_ns = None if duration is None else round(duration * NANOSECONDS)
        monitor = Monitor(namespace, config, bag, end_ns, second_odometry, local=not processes)
        executor = launcher_executor(composed=not processes)
        executor.add_node(monitor.node)
        host: NodeHost = ProcessHost(logs) if processes else ComposedHost(executor, logs)
        reason = "finished"
        stop = StopRequest()
        previous = (signal.signal(signal.SIGINT, stop), signal.signal(signal.SIGTERM, stop))
        try:
            for name, node in nodes.items():
                host.start(name, node)
            if view_port is not None:
                host.start_process("view", view_command(view_port, namespace))
            _start_when_connected(monitor, executor, namespace, host, stop,
                                  ground_truth=config.simulator["model"] == "rolling",
                                  second_odometry=second_odometry)
            last_flush = time.monotonic()
            while not stop.requested:
                # The executor runs callbacks in its own loop (the EventsExecutor's is C++)
                # until the monitor's timer or the end of the run wakes the checks below. (A
                # busy EventsExecutor does not honour a spin's timeout: the timer does.)
                monitor.wake = Future()
                executor.spin_until_future_complete(monitor.wake, timeout_sec=POLL_PERIOD)
                if end_ns is None and monitor.data.goal_end_ns is not None:
                    end_ns = monitor.end_ns = monitor.data.goal_end_ns  # a run to a goal ends with it
                if end_ns is not None and monitor.data.latest_ns >= end_ns:
                    # Stop time, then let the last answers and statistics arrive.
                    set_paused(monitor.node, executor, namespace, True, stop)
                    _spin_for(executor, host.drain_time)
                    if monitor.recorder is not None:
                        # A recorder behind the stack (a loaded machine) still has the tail of
                        # the run in its queues: take it before the writers go away.
                        _wait_for_tail(executor, monitor.recorder, end_ns, namespace)
                        drain(executor, monitor.recorder, host.drain_quiet)
                    break
                now = time.monotonic()
                if monitor.recorder is not None and now - last_flush >= FLUSH_PERIOD:
                    monitor.recorder.flush()  # after a SIGKILL every complete chunk is on disk
                    last_flush = now
                if progress is not None and duration:
                    progress(monitor.data.latest_ns / NANOSECONDS, duration)
                if monitor.recorder is not None and monitor.recorder.failure is not None:
                    reason = f"recording stopped: {monitor.recorder.failure}"
                    break
                failure = host.failure()
                if failure is not None:
                    reason = failure
                    break
            if stop.requested:
                reason = "interrupted"
        except NodeStartError as exc:
            reason = str(exc)
        except LaunchError:
            raise
        except Exception as exc:
            if processes:
                raise
            # A composed node's callback raised: the run ends as if that node had died.
            traceback.print_exc()
            reason = f"a node failed: {type(exc).__name__}: {exc}"
        finally:
            signal.signal(signal.SIGINT, previous[0])
            signal.signal(signal.SIGTERM, previous[1])
            monitor.close()  # what the nodes publish on their way out is not part of the run
            if monitor.recorder is not None and monitor.recorder.failure is not None:
                reason = f"recording stopped: {monitor.recorder.failure}"
            exit_codes = host.stop()
            executor.shutdown()
            monitor.node.destroy_node()
            rclpy.try_shutdown()  # which closes rcl's log file
            if not processes:
                name_log_file(logs)
    return LaunchOutcome(monitor.data.result(config, end_ns), reason, exit_codes, monitor.data.loop,
                         monitor.data.warnings, monitor.data.first_state_time)


class NodeStartError(RuntimeError):
    """A composed node could not start (it refused its parameters): the run ends, saying why."""


def composed_logging(logs: Path) -> list[str]:
    """rcl's global arguments for composed nodes: their log lines go to ``logs/nodes.log``
    (as each process's output goes to ``logs/NODE.log`` with ``processes``), not to the
    launcher's terminal."""
    os.environ["ROS_LOG_DIR"] = str(logs)  # read once, by rclpy.init
    return ["rrrobot", "--ros-args", "--disable-stdout-logs"]


COMPOSED_LOG = "nodes.log"


def name_log_file(logs: Path) -> None:
    """rcl names its log file after the executable and the process id: call it COMPOSED_LOG."""
    for path in logs.glob(f"*_{os.getpid()}_*.log"):
        path.replace(logs / COMPOSED_LOG)


def launcher_executor(*, composed: bool) -> Any:
    """The executor that spins the monitor and, composed, every node of the stack."""
    from rrrobot_msgs_py.ros import make_executor

    return make_executor("events" if composed else "single")


class NodeHost:
    """Where the stack's nodes run: started one by one, watched, stopped together."""

    drain_time = 0.5
    """Seconds of listening after time stopped, for messages still on their way."""
    drain_quiet = DRAIN_QUIET
    """Seconds without a new sample before a recording ends."""
    match_settle = 0.3
    """Seconds between seeing every endpoint in the graph and starting time: matching the
    endpoints of a discovered pair takes a little longer than discovering them."""
    clock_readers = 3
    """/clock subscriptions of the stack's nodes: the controller, the odometry, the markers."""

    def start(self, name: str, node: NodeLaunch) -> None:
        raise NotImplementedError

    def start_process(self, name: str, command: list[str]) -> None:
        raise NotImplementedError

    def failure(self) -> str | None:
        """Why the run cannot go on (a node died or ended its run), or None."""
        raise NotImplementedError

    def stop(self) -> dict[str, int | None]:
        """Stop every node (each says goodbye: the gait controller's zero command); exit codes."""
        raise NotImplementedError


class ProcessHost(NodeHost):
    """Each node a process of its own session (a terminal's Ctrl-C reaches the launcher
    alone, which stops the nodes in order), dying with the launcher (PARENT_ENV)."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.processes: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, node: NodeLaunch) -> None:
        self.start_process(name, node_command(node))

    def start_process(self, name: str, command: list[str]) -> None:
        from rrrobot_msgs_py.ros import PARENT_ENV

        log = (self.logs / f"{name}.log").open("wb")
        self.processes[name] = subprocess.Popen(
            command, stdout=log, stderr=subprocess.STDOUT,
            env={**os.environ, PARENT_ENV: str(os.getpid())}, start_new_session=True)

    def failure(self) -> str | None:
        dead = [n for n, p in self.processes.items() if p.poll() is not None]
        return f"{', '.join(dead)} exited early (see {self.logs}/{dead[0]}.log)" if dead else None

    def stop(self) -> dict[str, int | None]:
        return _stop(self.processes)


class ComposedHost(ProcessHost):
    """The nodes in this process, on the launcher's executor; ``--view`` stays a process.

    A node's callback that raises ends the run (:class:`NodeStartError`, the traceback in the
    log); a node that ends its own run (the simulator's broken model assumption) is reported
    as a process's exit would be.
    """

    drain_time = 0.05
    """Composed, nothing is on its way once the executor has nothing left to run."""
    drain_quiet = 0.05
    match_settle = 0.0
    """One participant holds every endpoint: its graph and its matches cannot disagree."""
    clock_readers = 1
    """One for every composed node (:meth:`share_sim_time`)."""

    def __init__(self, executor: Any, logs: Path) -> None:
        super().__init__(logs)
        self.executor = executor
        self.nodes: dict[str, Any] = {}
        self.time_source: Any = None
        """The first node's /clock subscription, which sets every composed node's sim time."""

    def start(self, name: str, node: NodeLaunch) -> None:
        options: dict[str, Any] = {"match_stable": 0.0} if node.kind == "simulator" else {}
        try:
            instance = node_class(node.kind)(list(node.ros_args), **options)
        except SystemExit as exc:  # a node refusing its parameters says why in one line
            raise NodeStartError(f"{name}: {exc.code}") from None
        self.share_sim_time(instance)
        self.nodes[name] = instance
        self.executor.add_node(instance)

    def share_sim_time(self, node: Any) -> None:
        """One /clock subscription sets the clocks of every composed node on sim time (the
        stack fixes use_sim_time, so none turns it off): each further one would cost a DDS
        delivery and a callback per step. rclpy gives each node a TimeSource of its own and
        no public handle on it."""
        if not node.get_parameter("use_sim_time").value:
            return
        if self.time_source is None:
            self.time_source = node._time_source
            return
        node._time_source.detach_node()  # drops its /clock subscription
        self.time_source.attach_clock(node.get_clock())

    def failure(self) -> str | None:
        for name, node in self.nodes.items():
            reason = getattr(node, "exit_reason", None)
            if reason is not None:
                return f"{name} ended the run: {reason}"
        return super().failure()

    def stop(self) -> dict[str, int | None]:
        import rclpy

        codes = super().stop()
        for name, node in self.nodes.items():
            shutdown = getattr(node, "on_shutdown", None)
            if shutdown is not None and rclpy.ok():
                shutdown()
            codes[name] = 1 if getattr(node, "exit_reason", None) is not None else 0
            self.executor.remove_node(node)
            node.destroy_node()
        return codes


CONNECT_TIMEOUT = 30.0
POLL_PERIOD = 0.05
"""Wall seconds between the launcher's checks (a dead node, a full disk, progress, flush)."""


def _start_when_connected(monitor: Monitor, executor: Any, namespace: str, host: NodeHost,
                          stop: Any, *,
                          ground_truth: bool = False, second_odometry: str | None = None) -> None:
    """Wait until every node's publishers and subscriptions are in the graph and the monitor's
    own subscriptions are matched with their publishers, then unpause: the first sample of
    every stream then reaches every reader."""
    node = monitor.node
    r = functools.partial(names.resolve, namespace=namespace)
    # The nodes' own subscriptions (/clock: the sim time of the controller, the odometry and
    # the marker node, which reads joint_states, odom and ground_truth too: its markers are
    # recorded from t = 0), plus each of the monitor's over DDS.
    needed_subscribers = {r(names.JOINT_STATES): 2, r(names.IMU): 1, r(names.JOINT_COMMANDS): 1,
                          names.CLOCK: host.clock_readers, r(names.GAIT_REFERENCE): 0, r(names.ODOM): 1}
    needed_publishers = {r(names.JOINT_STATES): 1, r(names.IMU): 1, r(names.JOINT_COMMANDS): 1,
                         r(names.GAIT_REFERENCE): 1, r(names.ODOM): 1, names.CLOCK: 1,
                         r(names.ROBOT_MARKERS): 1}
    if ground_truth:  # the simulator's, read by the marker node
        needed_subscribers[r(names.GROUND_TRUTH)] = 1
        needed_publishers[r(names.GROUND_TRUTH)] = 1
    if second_odometry is not None:  # its imu and clock subscriptions, its odom
        needed_subscribers[r(names.IMU)] += 1
        needed_subscribers[names.CLOCK] += host.clock_readers - 1
        needed_publishers[r(names.SECOND_ODOM[second_odometry])] = 1
    for topic in monitor.dds_topics:
        if topic in needed_publishers:
            needed_subscribers[topic] = needed_subscribers.get(topic, 0) + 1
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
        if host.failure() is not None:
            return  # the caller reports the dead node
        if time.monotonic() > deadline:
            raise LaunchError(f"the stack did not connect within {CONNECT_TIMEOUT:.0f} s: "
                               f"missing {', '.join(missing)}")
    _spin_for(executor, host.match_settle)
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
