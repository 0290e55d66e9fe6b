"""The rclpy side of the contract: QoS profiles, declared parameters, diagnostics, node mains.

Only the nodes import this module; the cores never do. Messages travel as the CDR bytes of
:mod:`rrrobot_msgs_py.messages` (rclpy publishes ``bytes`` raw and raw subscriptions hand
them over undecoded), so nodes, offline runs and bags share one codec.
"""

from __future__ import annotations

import importlib
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import DiagnosticArrayMsg, DiagnosticStatusMsg
from rrrobot_msgs_py.parameters import ParameterSpec, ParameterValueError
from rrrobot_msgs_py.qos import TOPIC_QOS, QosSpec, publisher_spec


def qos_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if spec.history == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


def topic_qos(topic: str) -> QoSProfile:
    """The profile to subscribe to ``topic`` with."""
    return qos_profile(TOPIC_QOS[topic])


RCLError: type[Exception] = rclpy_implementation.RCLError
"""What rclpy raises when rcl fails, e.g. a publish that a full history refused."""


BLOCKED_PUBLISH_LIMIT = 10.0
"""Seconds a keep-all writer retries a sample its full history refused before it gives up."""


class RawPublisher:
    """Publishes CDR bytes; a failed publish (a reader that stopped taking samples, a
    shutting-down context) is reported on /diagnostics and the node goes on.

    A writer that ``may_block`` (keep-all: lockstep's streams) retries a sample that its full
    history refused — DDS gives up after its blocking time while a slow reader, a recorder on
    a loaded machine, still catches up — so lockstep waits for its slowest reader instead of
    losing the sample; only after :data:`BLOCKED_PUBLISH_LIMIT` s is it counted as lost.
    """

    def __init__(self, node: Node, topic: str, *, may_block: bool = False,
                 diagnostics: Diagnostics | None = None, type_name: str | None = None) -> None:
        """``type_name`` overrides the topic's type in the contract (``cmd_vel`` as a Twist)."""
        self._node = node
        self._topic = topic
        self._diagnostics = diagnostics
        self._retry = may_block
        self.matched = 0
        self._publisher = node.create_publisher(
            message_class(type_name) if type_name else msg_type(topic), topic,
            qos_profile(publisher_spec(topic, may_block=may_block)),
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched))
        self._local = _LOCAL_READERS.setdefault(self._publisher.topic_name, [])
        self.failures = 0
        self.blocked = 0
        """Refusals of a full history that a retry got past (lockstep waited for a reader)."""

    def _on_matched(self, info: Any) -> None:
        self.matched = int(info.current_count)

    def readers_matched(self) -> bool:
        """True once DDS has matched every subscription the graph shows: discovery sees a
        reader before it is matched, and a volatile sample published in between is lost."""
        return self.matched >= self._publisher.get_subscription_count()

    def has_readers(self) -> bool:
        """True while any subscription to this topic is in the graph, or a reader in this
        process takes the samples straight from the publisher (a composed recorder)."""
        return bool(self._local) or bool(self._publisher.get_subscription_count())

    def publish(self, data: bytes, stamp_ns: int = 0) -> bool:
        deadline = None
        while True:
            try:
                self._publisher.publish(data)
            except RCLError as exc:
                if deadline is None:
                    deadline = time.monotonic() + BLOCKED_PUBLISH_LIMIT
                if self._retry and rclpy.ok() and time.monotonic() < deadline:
                    self.blocked += 1
                    continue
                reason = str(exc).splitlines()[0]
                break
            else:
                # Outside the retry: a reader's own error must not publish the sample twice.
                for reader in self._local:
                    reader(data)
                return True
        self.failures += 1
        message = f"publishing {self._topic} failed ({reason})"
        if self._diagnostics is not None:
            self._diagnostics.report(DiagnosticStatusMsg.ERROR, f"publish {self._topic}", message,
                                     stamp_ns, {"failures": self.failures})
        else:
            self._node.get_logger().error(message, throttle_duration_sec=1.0)
        return False

    def wait_for_acknowledgement(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until every reliable reader has acknowledged what was
        published; True if they have (at once when there are none)."""
        return self._publisher.wait_for_all_acked(Duration(nanoseconds=round(timeout * 1e9)))


_LOCAL_READERS: dict[str, list[Callable[[bytes], None]]] = {}
"""Readers of each topic (resolved name) in this process that take what its RawPublishers
publish straight from them, as rclcpp's intra-process communication hands a message to the
subscriptions of its own process without DDS: the composed launcher's monitor and recorder.
They see every sample, in publish order, at the cost of a call."""


def add_local_reader(topic: str, reader: Callable[[bytes], None]) -> None:
    """Hand ``reader`` every sample this process's RawPublishers publish on ``topic``
    (resolved), those created later included."""
    _LOCAL_READERS.setdefault(topic, []).append(reader)


def remove_local_reader(topic: str, reader: Callable[[bytes], None]) -> None:
    readers = _LOCAL_READERS.get(topic, [])
    if reader in readers:
        readers.remove(reader)


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)  # type: ignore[no-any-return]


def msg_type(topic: str) -> type:
    return message_class(names.TOPIC_TYPES[topic])


_PARAMETER_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "int": ParameterType.PARAMETER_INTEGER,
    "float": ParameterType.PARAMETER_DOUBLE,
    "str": ParameterType.PARAMETER_STRING,
    "float_list": ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, type=_PARAMETER_TYPES[spec.kind],
                            description=spec.describe(), read_only=spec.read_only)
    if spec.kind == "float" and (spec.low is not None or spec.high is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low if spec.low is not None else -math.inf),
            to_value=float(spec.high if spec.high is not None else math.inf), step=0.0)]
    if spec.kind == "int" and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(
            from_value=int(spec.low if spec.low is not None else -(2**63)),
            to_value=int(spec.high if spec.high is not None else 2**63 - 1), step=1)]
    if spec.choices:
        d.additional_constraints = f"one of: {', '.join(spec.choices)}"
    return d


USE_SIM_TIME = "use_sim_time"
SIM_TIME_FIXED = ("use_sim_time is fixed: true on every node of this stack but the simulator, "
                  "which publishes /clock and paces itself by the wall clock")


class ParameterBinder:
    """Declares a node's parameters from a table and validates every change.

    ``on_change(changes)`` gets the validated new values; if it raises ValueError the whole
    set is refused with that reason and the old values stay. ``use_sim_time`` is fixed at
    ``sim_time`` (:data:`SIM_TIME_FIXED`): another value is refused at start-up in one line,
    and at run time with that reason.
    """

    def __init__(self, node: Node, table: Mapping[str, ParameterSpec],
                 on_change: Callable[[dict[str, Any]], None], *, sim_time: bool = True) -> None:
        self._node = node
        self._sim_time = sim_time
        self._table = table
        self._on_change = on_change
        self.values: dict[str, Any] = {}
        overrides = _start_up_overrides(node)
        requested = overrides.get(USE_SIM_TIME)
        if requested is not None and requested.value is not sim_time:
            raise SystemExit(f"{node.get_name()}: {SIM_TIME_FIXED}; got {USE_SIM_TIME}:={requested.value}")
        node.set_parameters([Parameter(USE_SIM_TIME, Parameter.Type.BOOL, sim_time)])
        for name, spec in table.items():
            default: Any = spec.default
            if name in overrides:
                try:
                    overrides[name] = _as_declared_type(spec, overrides[name])
                    # The range and choices in the table's words (rclpy's own refusal of an
                    # out-of-range override is an exception from declare_parameter).
                    given = overrides[name].value
                    spec.validate(list(given) if spec.kind == "float_list" else given)
                except ParameterValueError as exc:
                    raise SystemExit(f"{node.get_name()}: {exc}") from exc
            if spec.kind == "float_list" and not default:
                value = _declare_double_array(node, spec, overrides)
            else:
                value = node.declare_parameter(name, default, descriptor(spec)).value
            try:
                self.values[name] = spec.validate(list(value) if spec.kind == "float_list" else value)
            except ParameterValueError as exc:
                raise SystemExit(f"{node.get_name()}: {exc}") from exc
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._callback)

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        """Integers for doubles, as ROS users write them (``ros2 param set ... kp 3``); any
        other mismatch is left for rclpy to refuse with its one-line reason."""
        coerced = []
        for parameter in parameters:
            spec = self._table.get(parameter.name)
            try:
                coerced.append(_as_declared_type(spec, parameter) if spec is not None else parameter)
            except ParameterValueError:
                coerced.append(parameter)
        return coerced

    def _callback(self, parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        try:
            for parameter in parameters:
                if parameter.name == USE_SIM_TIME and parameter.value is not self._sim_time:
                    raise ValueError(SIM_TIME_FIXED)
                spec = self._table.get(parameter.name)
                if spec is None:
                    continue  # use_sim_time and other parameters rclpy owns
                value = parameter.value
                if spec.kind == "float_list":
                    value = list(value) if value is not None else []
                changes[parameter.name] = spec.validate(value)
            if changes:
                self._on_change(changes)
        except ValueError as exc:
            self._node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.values.update(changes)
        return SetParametersResult(successful=True)


def _declare_double_array(node: Node, spec: ParameterSpec, overrides: dict[str, Parameter]) -> list[float]:
    """Declare ``spec``, an array of doubles that is empty by default. rclpy takes an empty
    list for a byte array, and a bare type for unset ("not set" to `ros2 param get`, left out
    of `ros2 param dump`): declare the type, then set a typed empty value unless a non-empty
    override gave one (a read-only parameter gets its read-only descriptor after that)."""
    name = spec.name
    if name in overrides and not overrides[name].value:
        del overrides[name]
    writable = descriptor(spec)
    writable.read_only = False
    value = node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, writable).value
    if value is None:
        node.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])])
        value = []
    if spec.read_only:
        node.set_descriptor(name, descriptor(spec))
    return list(value)


def _start_up_overrides(node: Node) -> dict[str, Parameter]:
    """The node's ``-p`` and params-file values, which rclpy checks against the declared type
    before any callback runs. rclpy keeps them in ``Node._parameter_overrides`` and offers no
    public accessor; coercing them there is what lets ``-p kp:=3`` declare a double."""
    overrides: dict[str, Parameter] = getattr(node, "_parameter_overrides", {})
    return overrides


_INTEGER_TO_DOUBLE = {
    ("float", Parameter.Type.INTEGER): Parameter.Type.DOUBLE,
    ("float_list", Parameter.Type.INTEGER_ARRAY): Parameter.Type.DOUBLE_ARRAY,
}


def _as_declared_type(spec: ParameterSpec, parameter: Parameter) -> Parameter:
    """``parameter`` with integers turned into the doubles ``spec`` declares.

    Raises
    ------
    ParameterValueError
        If the value has another type than the spec's (after that conversion); the message
        names the parameter, the expected type and the value.
    """
    target = _INTEGER_TO_DOUBLE.get((spec.kind, parameter.type_))
    if target is not None:
        value = parameter.value
        converted = float(value) if target == Parameter.Type.DOUBLE else [float(v) for v in value]
        return Parameter(parameter.name, target, converted)
    expected = Parameter.Type(_PARAMETER_TYPES[spec.kind])
    empty_list = spec.kind == "float_list" and parameter.type_ in _EMPTY_ARRAY_TYPES and not parameter.value
    if parameter.type_ != expected and not empty_list:
        raise ParameterValueError(
            f"{spec.name} must be {_TYPE_WORDS[spec.kind]}, got {parameter.value!r}")
    return Parameter(parameter.name, expected, []) if empty_list else parameter


_TYPE_WORDS = {"bool": "true or false", "int": "an integer", "float": "a number",
               "str": "a string", "float_list": "a list of numbers"}
_EMPTY_ARRAY_TYPES = frozenset({Parameter.Type.NOT_SET, Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY,
                                Parameter.Type.INTEGER_ARRAY, Parameter.Type.DOUBLE_ARRAY,
                                Parameter.Type.STRING_ARRAY})


class Diagnostics:
    """Publishes DiagnosticStatus on /diagnostics and logs it; repeats are rate limited."""

    def __init__(self, node: Node, component: str, min_interval: float = 1.0) -> None:
        self._node = node
        self._component = component
        self._min_interval = min_interval
        self._last: dict[str, float] = {}
        self._publisher = RawPublisher(node, names.DIAGNOSTICS)
        self.counts: dict[str, int] = {}

    def report(self, level: int, key: str, message: str, stamp_ns: int,
               values: Mapping[str, object] | None = None, *, log: bool = True) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if log and now - self._last.get(key, -math.inf) < self._min_interval:
            return
        self._last[key] = now
        status = DiagnosticStatusMsg(
            level=level, name=f"{self._node.get_fully_qualified_name()}: {key}", message=message,
            hardware_id=self._component,
            values=tuple((k, str(v)) for k, v in {**(values or {}), "count": self.counts[key]}.items()))
        self._publisher.publish(DiagnosticArrayMsg(stamp_ns, (status,)).encode())
        if log:
            # rclpy binds one severity to each logging call site: two sites, not one.
            logger = self._node.get_logger()
            if level >= DiagnosticStatusMsg.ERROR:
                logger.error(f"{key}: {message}")
            else:
                logger.warning(f"{key}: {message}")


def make_executor(default: str = "single") -> Executor:
    """rclpy's SingleThreadedExecutor (``default`` "single") or the C++ EventsExecutor
    ("events", experimental in Jazzy); ``RRROBOT_EXECUTOR`` overrides ``default``.

    Each node's own process spins the SingleThreadedExecutor: with the EventsExecutor, on a
    loaded machine (load average 8-16 on 2 cores), a node process was seen to stop receiving
    one of its subscriptions mid-run, silently, and a recording then missed samples. The
    composed stack (``rrrobot launch``) spins the EventsExecutor, a sixth of the time per
    callback: there the recorder takes the per-step streams from the publishers themselves
    (:func:`add_local_reader`), not through a subscription, and lockstep sends an unanswered
    state again.
    """
    if os.environ.get("RRROBOT_EXECUTOR", default) == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


class StopRequest:
    """Set by SIGINT/SIGTERM; checked between callbacks, so no callback is cut in half."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: object) -> None:
        self.requested = True
        if _orphaned():
            # The launcher is gone: a clean shutdown gets ORPHAN_GRACE, then SIGALRM ends
            # the process, so no node outlives its launcher by more than about a second.
            signal.setitimer(signal.ITIMER_REAL, ORPHAN_GRACE)

    def install(self) -> None:
        signal.signal(signal.SIGINT, self)  # also when started in the background
        signal.signal(signal.SIGTERM, self)


def spin_node(node_factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The body of every node's ``main()``: init, spin, clean shutdown on Ctrl-C or SIGTERM,
    or when the node sets an ``exit_reason`` (printed, exit status 1).

    rclpy's own signal handler would shut the context down before the node can say goodbye;
    instead a signal only sets a flag, the spin loop (which wakes every 0.1 s) ends, the
    node's ``on_shutdown`` (a zero torque command, for instance) still reaches the wire, and
    then everything is torn down.
    """
    if wants_help(sys.argv[1:] if args is None else args):
        print(_help_text(node_factory))
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    die_with_parent()
    node: Node | None = None
    status = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not stop.requested and getattr(node, "exit_reason", None) is None:
            executor.spin_once(timeout_sec=0.1)
        reason = getattr(node, "exit_reason", None)
        if reason is not None:  # the node ended its own run (a simulation that cannot go on)
            print(reason, file=sys.stderr)
            status = 1
    except ExternalShutdownException:
        pass
    except SystemExit as exc:
        if exc.code not in (None, 0):
            print(exc.code, file=sys.stderr)
            status = 2
    finally:
        if node is not None:
            shutdown = getattr(node, "on_shutdown", None)
            if shutdown is not None and rclpy.ok():
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


PARENT_ENV = "RRROBOT_PARENT_PID"
"""Set by ``rrrobot launch`` for the nodes it starts: the launcher's process id."""
_PR_SET_PDEATHSIG = 1


ORPHAN_GRACE = 0.7
"""Seconds a node whose launcher died has for its clean shutdown."""


def _orphaned() -> bool:
    parent = os.environ.get(PARENT_ENV)
    return bool(parent) and os.getppid() != int(parent or 0)


def die_with_parent() -> None:
    """Ask the kernel for SIGTERM when the launcher that started this node dies, however it
    dies (SIGKILL included), so no node outlives it; SIGTERM ends the node cleanly."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != int(parent):  # the launcher died before the request took hold
        os.kill(os.getpid(), signal.SIGTERM)


def wants_help(args: list[str]) -> bool:
    """``--help``/``-h`` before any ``--ros-args`` (after it, rcl owns the arguments)."""
    head = args[:args.index("--ros-args")] if "--ros-args" in args else args
    return any(a in ("-h", "--help") for a in head)


def _help_text(node_factory: Callable[[], Node]) -> str:
    table: Mapping[str, ParameterSpec] = getattr(node_factory, "PARAMETER_TABLE", {})
    return node_help(sys.modules[getattr(node_factory, "__module__", "__main__")], table,
                     sim_time=getattr(node_factory, "SIM_TIME", True))


def node_help(module: ModuleType, table: Mapping[str, ParameterSpec], *, sim_time: bool = True) -> str:
    """A node's ``--help``: its module's docstring, how ``ros2 run`` starts it (the console
    script that runs the module's ``main``) and its parameters with defaults, units, ranges."""
    from importlib.metadata import entry_points

    name = module.__spec__.name if module.__spec__ is not None else module.__name__
    executables = sorted(e.name for e in entry_points(group="console_scripts") if e.value == f"{name}:main")
    command = f"ros2 run {name.split('.')[0]} {executables[0] if executables else name}"
    ros_args = "-p NAME:=VALUE --params-file FILE " if table else ""
    lines = [(module.__doc__ or "").strip(), "",
             f"Usage: {command} [--ros-args {ros_args}-r __ns:=/NAMESPACE]", "", "Parameters:"]
    lines += [f"  {key} (default {spec.default!r}): {spec.describe()}" for key, spec in table.items()]
    lines.append(f"  {USE_SIM_TIME} (default {sim_time}): {SIM_TIME_FIXED}")
    return "\n".join(lines)

