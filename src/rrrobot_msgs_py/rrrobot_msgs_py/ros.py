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
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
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


class RawPublisher:
    """Publishes CDR bytes; a failed publish (a reader that stopped taking samples, a
    shutting-down context) is reported on /diagnostics and the node goes on."""

    def __init__(self, node: Node, topic: str, *, may_block: bool = False,
                 diagnostics: Diagnostics | None = None) -> None:
        self._node = node
        self._topic = topic
        self._diagnostics = diagnostics
        self._publisher = node.create_publisher(msg_type(topic), topic,
                                                qos_profile(publisher_spec(topic, may_block=may_block)))
        self.failures = 0

    def publish(self, data: bytes, stamp_ns: int = 0) -> bool:
        try:
            self._publisher.publish(data)
        except RCLError as exc:
            self.failures += 1
            message = f"publishing {self._topic} failed ({str(exc).splitlines()[0]})"
            if self._diagnostics is not None:
                self._diagnostics.report(DiagnosticStatusMsg.ERROR, f"publish {self._topic}", message,
                                         stamp_ns, {"failures": self.failures})
            else:
                self._node.get_logger().error(message, throttle_duration_sec=1.0)
            return False
        return True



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


class ParameterBinder:
    """Declares a node's parameters from a table and validates every change.

    ``on_change(changes)`` gets the validated new values; if it raises ValueError the whole
    set is refused with that reason and the old values stay.
    """

    def __init__(self, node: Node, table: Mapping[str, ParameterSpec],
                 on_change: Callable[[dict[str, Any]], None]) -> None:
        self._node = node
        self._table = table
        self._on_change = on_change
        self.values: dict[str, Any] = {}
        for name, spec in table.items():
            default: Any = spec.default
            if spec.kind == "float_list" and not default:
                default = Parameter.Type.DOUBLE_ARRAY  # an empty list has no type of its own
            value = node.declare_parameter(name, default, descriptor(spec)).value
            if value is None:
                value = []
            try:
                self.values[name] = spec.validate(list(value) if spec.kind == "float_list" else value)
            except ParameterValueError as exc:
                raise SystemExit(f"{node.get_name()}: {exc}") from exc
        node.add_on_set_parameters_callback(self._callback)

    def _callback(self, parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        try:
            for parameter in parameters:
                spec = self._table.get(parameter.name)
                if spec is None:
                    continue  # use_sim_time and other parameters rclpy owns
                value = parameter.value
                if spec.kind == "float_list":
                    value = list(value) if value is not None else []
                elif spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                changes[parameter.name] = spec.validate(value)
            if changes:
                self._on_change(changes)
        except ValueError as exc:
            self._node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.values.update(changes)
        return SetParametersResult(successful=True)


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
            logger = self._node.get_logger()
            (logger.error if level >= DiagnosticStatusMsg.ERROR else logger.warning)(f"{key}: {message}")


def make_executor() -> Executor:
    """rclpy's C++ EventsExecutor where it exists (several times less overhead per callback
    than the Python SingleThreadedExecutor, which dominates a lockstep step otherwise);
    ``RRROBOT_EXECUTOR=single`` selects the classic one."""
    if os.environ.get("RRROBOT_EXECUTOR", "events") == "events":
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

    def install(self) -> None:
        signal.signal(signal.SIGINT, self)  # also when started in the background
        signal.signal(signal.SIGTERM, self)


def spin_node(node_factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The body of every node's ``main()``: init, spin, clean shutdown on Ctrl-C or SIGTERM.

    rclpy's own signal handler would shut the context down before the node can say goodbye;
    instead a signal only sets a flag, the spin loop (which wakes every 0.1 s) ends, the
    node's ``on_shutdown`` (a zero torque command, for instance) still reaches the wire, and
    then everything is torn down.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    node: Node | None = None
    status = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not stop.requested:
            executor.spin_once(timeout_sec=0.1)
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


def sim_time_override() -> list[Parameter]:
    """Every node but the simulator runs on /clock (DESIGN.md)."""
    return [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
