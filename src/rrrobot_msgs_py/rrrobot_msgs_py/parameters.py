"""Every ROS parameter of the stack, with description, unit and range: one table that the
nodes turn into ParameterDescriptors and that ``rrrobot simulate/launch`` validate
``-p NAME:=VALUE`` and ``--params FILE`` against.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from rrrobot_msgs_py.imu_noise import PRESETS
from rrrobot_msgs_py.names import (
    ATTITUDE_SOURCES,
    GAIT_NAMES,
    IMU_ORIENTATIONS,
    MODEL_NAMES,
    ODOMETRY_METHODS,
)


class ParameterValueError(ValueError):
    """A parameter value outside its type or range; the message gives the reason."""


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: ``kind`` is float, int, bool, str, float_list."""

    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None
    read_only: bool = False

    @property
    def kind(self) -> str:
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "int"
        if isinstance(self.default, float):
            return "float"
        if isinstance(self.default, str):
            return "str"
        return "float_list"

    def describe(self) -> str:
        """Description with unit and range, as shown in a ParameterDescriptor and --help."""
        parts = [self.description]
        if self.unit:
            parts.append(f"[{self.unit}]")
        if self.choices:
            parts.append(f"one of: {', '.join(self.choices)}")
        if self.low is not None or self.high is not None:
            parts.append(f"range {self.low if self.low is not None else '-inf'} .. "
                         f"{self.high if self.high is not None else 'inf'}")
        return " ".join(parts)

    def validate(self, value: Any) -> Any:
        """The value converted to this parameter's type, or ParameterValueError."""
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise ParameterValueError(f"{self.name} must be true or false, got {value!r}")
            return value
        if kind == "str":
            if isinstance(value, bool) and str(value).lower() in self.choices:
                value = str(value).lower()  # YAML reads the choice `true` as a boolean
            if not isinstance(value, str):
                raise ParameterValueError(f"{self.name} must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ParameterValueError(
                    f"{self.name}={value!r} is not valid; choose one of: {', '.join(self.choices)}")
            return value
        if kind == "float_list":
            if not isinstance(value, list | tuple) or not all(_is_number(v) for v in value):
                raise ParameterValueError(f"{self.name} must be a list of numbers, got {value!r}")
            values = [float(self._representable(v)) for v in value]
            if self.length is not None and values and len(values) != self.length:
                raise ParameterValueError(f"{self.name} needs {self.length} values, got {len(values)}")
            for v in values:
                self._check_range(v)
            return values
        if not _is_number(value):
            raise ParameterValueError(f"{self.name} must be a number, got {value!r}")
        self._check_range(float(self._representable(value)))
        if kind == "int":
            if float(value) != int(value):
                raise ParameterValueError(f"{self.name} must be an integer, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        self._check_range(value)
        return value

    def _representable(self, value: int | float) -> int | float:
        """``value`` if a ROS parameter (int64 or double) can hold it."""
        if isinstance(value, int) and not -(2**63) <= value < 2**63:
            raise ParameterValueError(f"{self.name} is an integer beyond a 64-bit parameter's range")
        return value

    def _check_range(self, value: float) -> None:
        if not math.isfinite(value):
            raise ParameterValueError(f"{self.name} must be finite, got {value}")
        if self.low is not None and value < self.low:
            raise ParameterValueError(
                f"{self.name}={value} is below its minimum {self.low} {self.unit}".rstrip())
        if self.high is not None and value > self.high:
            raise ParameterValueError(
                f"{self.name}={value} is above its maximum {self.high} {self.unit}".rstrip())


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _table(*specs: ParameterSpec) -> dict[str, ParameterSpec]:
    return {s.name: s for s in specs}


LOCKSTEP_PEER = ("The simulator steps in lockstep (set with its own lockstep; `-p lockstep:=...` sets "
                 "every node): every state is answered from the first")

IMU_FIGURES = (
    ParameterSpec("imu_preset", "ideal", "IMU noise figures: ideal (exact) or consumer (a BMI088-class "
                  "MEMS IMU after an at-rest turn-on calibration)", choices=tuple(PRESETS), read_only=True),
    ParameterSpec("imu_gyro_noise_density", 0.0, "Gyro white noise (0: the preset's)", "rad/s/sqrt(Hz)",
                  0.0, 1.0, read_only=True),
    ParameterSpec("imu_gyro_random_walk", 0.0, "Gyro bias random walk (0: the preset's)",
                  "rad/s^2/sqrt(Hz)", 0.0, 1.0, read_only=True),
    ParameterSpec("imu_accel_noise_density", 0.0, "Accelerometer white noise (0: the preset's)",
                  "m/s^2/sqrt(Hz)", 0.0, 10.0, read_only=True),
    ParameterSpec("imu_accel_random_walk", 0.0, "Accelerometer bias random walk (0: the preset's)",
                  "m/s^3/sqrt(Hz)", 0.0, 10.0, read_only=True),
)
"""The IMU's noise figures: the simulator adds that noise, the odometry propagates it."""

SIMULATOR = _table(
    ParameterSpec("model", "roll_yaw", "Dynamics model", choices=MODEL_NAMES, read_only=True),
    *IMU_FIGURES,
    ParameterSpec("imu_gyro_bias", [], "Gyro turn-on bias (empty: drawn from the preset's spread)",
                  "rad/s", -1.0, 1.0, length=3, read_only=True),
    ParameterSpec("imu_accel_bias", [], "Accelerometer turn-on bias (empty: drawn from the preset's "
                  "spread)", "m/s^2", -10.0, 10.0, length=3, read_only=True),
    ParameterSpec("imu_seed", 0, "Seed of every IMU noise draw (same seed, same samples)", "",
                  0, 2 ** 31 - 1, read_only=True),
    ParameterSpec("imu_orientation", "true", "What the imu's orientation carries: the true attitude, "
                  "or none (a raw IMU: covariance[0] = -1)", choices=IMU_ORIENTATIONS, read_only=True),
    ParameterSpec("physics_rate", 1000.0, "RK4 integration rate", "Hz", 10.0, 100000.0),
    ParameterSpec("publish_rate", 200.0, "State publication rate; in lockstep, the step rate",
                  "Hz", 1.0, 10000.0),
    ParameterSpec("body_mass", 3.0, "Each body point mass m_m", "kg", 1e-3, 1000.0, read_only=True),
    ParameterSpec("leg_mass", 0.2, "Leg end mass m_l", "kg", 1e-4, 100.0, read_only=True),
    ParameterSpec("leg_length", 0.1, "Hip to leg mass l", "m", 1e-3, 10.0, read_only=True),
    ParameterSpec("hip_offset", 0.2, "Body centre to hip b", "m", 1e-3, 10.0, read_only=True),
    ParameterSpec("roll_damping", 0.0, "Viscous damping on roll", "N m s/rad", 0.0, 100.0),
    ParameterSpec("yaw_damping", 0.0, "Viscous damping on yaw", "N m s/rad", 0.0, 100.0),
    ParameterSpec("torque_limit", 1.0, "Motor current limit: the largest leg torque at any speed",
                  "N m", 1e-6, 100.0),
    ParameterSpec("max_leg_speed", 10.0, "Motor no-load speed: the deliverable torque falls "
                  "linearly from torque_limit at rest to 0 at this leg speed", "rad/s", 0.1, 1000.0),
    ParameterSpec("joint_damping", 0.0, "Viscous friction in each leg joint (0: the paper's "
                  "frictionless joints)", "N m s/rad", 0.0, 1.0),
    ParameterSpec("joint_friction", 0.0, "Coulomb friction in each leg joint (0: the paper's "
                  "frictionless joints)", "N m", 0.0, 1.0),
    ParameterSpec("command_timeout", 0.1, "Realtime mode: a command older than this becomes zero torque",
                  "s", 1e-3, 10.0),
    ParameterSpec("lockstep", True, "Advance only when the command answering the state arrived "
                  "(chosen at start-up)", read_only=True),
    ParameterSpec("publish_clock", True, "Publish /clock from the simulation time"),
    ParameterSpec("start_paused", False, "Start with time stopped until ~/pause is called with "
                  "false (lets a launcher connect every subscriber before t = 0)"),
    ParameterSpec("initial_leg_angles", [], "Leg angles (phi1, phi2) at rest at t = 0; empty: "
                  "the gait's start pose ((0, 0) for the simulator alone)", "rad", -100.0, 100.0,
                  length=2),
    # The rolling model (docs/interface.md, "The rolling model"); the other models ignore these.
    ParameterSpec("hull_radius", 0.0, "Rolling: radius R of the hull's spherical underside, centred "
                  "at B (0: hip_offset)", "m", 0.0, 10.0, read_only=True),
    ParameterSpec("hull_mass", 1.0, "Rolling: hull mass m_h", "kg", 1e-4, 1000.0, read_only=True),
    ParameterSpec("hull_com_depth", 0.0, "Rolling: depth d_h of the hull's centre of mass below B "
                  "(0: 3R/8, a solid hemisphere's)", "m", 0.0, 10.0, read_only=True),
    ParameterSpec("hull_inertia", [], "Rolling: hull inertia [Ixx, Iyy, Izz] about its centre of mass "
                  "in base_link axes (empty: a solid hemisphere's)", "kg m^2", 1e-9, 1000.0, length=3,
                  read_only=True),
    ParameterSpec("gravity", 9.81, "Rolling: gravitational acceleration, along -z", "m/s^2", 0.01, 100.0,
                  read_only=True),
    ParameterSpec("pitch_damping", 0.0, "Rolling: viscous damping on the body pitch rate (roll_damping "
                  "and yaw_damping act on the body x and z rates)", "N m s/rad", 0.0, 100.0),
    ParameterSpec("initial_pitch", [], "Rolling: pitch at rest at t = 0 (empty: the static equilibrium "
                  "of the start pose)", "rad", -1.5, 1.5, length=1),
    ParameterSpec("friction_coefficient", 0.5, "Rolling: the floor's friction coefficient; a run that "
                  "needs more is warned about", "", 1e-3, 10.0),
)

ROLLING_RADIUS = ParameterSpec("radius", 0.2, "Rolling radius r in nu = r roll_rate (paper: b); the "
                               "steering's rest-equivalent position rolls back by it", "m", 1e-4, 100.0)

GAIT_CONTROLLER = _table(
    ParameterSpec("gait", "gait3", f"Gait to track: a built-in one ({', '.join(GAIT_NAMES)}) or a "
                  "gait file's of the library or gait_path (`rrrobot gaits list`)"),
    ParameterSpec("gait_path", "", "Directories of user gait files (docs/gait-files.md), separated "
                  "by ':', searched before the installed library (RRROBOT_GAIT_PATH adds more)",
                  read_only=True),
    ParameterSpec("kp", 2.0, "PD proportional gain", "N m/rad", 0.0, 1000.0),
    ParameterSpec("kd", 0.1, "PD derivative gain", "N m s/rad", 0.0, 100.0),
    ParameterSpec("feedforward_inertia", 2e-3, "Inertia times reference acceleration added as "
                  "feed-forward (0 disables)", "kg m^2", 0.0, 10.0),
    ParameterSpec("torque_limit", 1.0, "Limit on each commanded torque", "N m", 1e-6, 100.0),
    ParameterSpec("lockstep", True, LOCKSTEP_PEER, read_only=True),
    ParameterSpec("control_rate", 200.0, "Most states answered per second of sim time; a "
                  "simulator in lockstep gets an answer to every state", "Hz", 1.0, 10000.0),
    ParameterSpec("cycles", 0, "Gait cycles before holding the start pose (0 = forever)", "", 0, 1e6),
    ParameterSpec("start_delay", 0.0, "Seconds the legs hold their initial pose before the first gait "
                  "starts (the robot at rest while the IMU calibrates: odometry rest_window)", "s",
                  0.0, 600.0, read_only=True),
    ParameterSpec("amplitude", math.pi / 8, "Gait 3 amplitude a", "rad", 0.0, math.pi),
    ParameterSpec("frequency", 5.0, "Gait 3 frequency omega", "rad/s", 1e-3, 100.0),
    ParameterSpec("phase", [0.0, math.pi / 2], "Gait 3 phases (beta_1, beta_2)", "rad",
                  -100.0, 100.0, length=2),
    ParameterSpec("offset", [0.0, math.pi / 2], "Gait 3 offsets (gamma_1, gamma_2)", "rad",
                  -100.0, 100.0, length=2),
    ParameterSpec("ramp_time", 1.0, "Gait 3 envelope ramp time", "s", 1e-3, 100.0),
    # Steering (rrrobot_gaits.steering): cmd_vel and goal_pose turned into library gaits.
    ParameterSpec("enable_stamped_cmd_vel", True, "cmd_vel is geometry_msgs/TwistStamped (as Jazzy's "
                  "diff_drive_controller reads it); false: geometry_msgs/Twist (Nav2's parameter)",
                  read_only=True),
    ParameterSpec("goal", [], "Drive to this point [x, y] in odom with the odometry in the loop, then "
                  "hold (empty: none, and emptying it cancels one; goal_pose sets it)", "m",
                  -1000.0, 1000.0, length=2),
    ParameterSpec("cmd_vel_timeout", 0.5, "A cmd_vel older than this (by its stamp, or its arrival if "
                  "unstamped) counts as zero: the gait winds down and the legs hold", "s", 1e-3, 600.0),
    ParameterSpec("heading_hysteresis", math.radians(10.0), "A translating gait in use is kept while its "
                  "direction is within this of the best one's (and a turn on a tie goes on)", "rad",
                  0.0, math.pi / 2),
    ParameterSpec("turn_threshold", math.radians(50.0), "The robot turns first when no translating gait "
                  "points within this of the way to go", "rad", 0.0, math.pi),
    ParameterSpec("goal_tolerance", 2e-3, "A goal is reached when the rest-equivalent estimate is within "
                  "this of it", "m", 1e-6, 10.0),
    ParameterSpec("settle_tolerance", 2e-4, "At the goal, the robot is at rest once its rocking has moved "
                  "B slower than this (radius x angular speed) for 2 s", "m/s", 1e-7, 1.0),
    ROLLING_RADIUS,
)

ODOMETRY = _table(
    ParameterSpec("lockstep", True, LOCKSTEP_PEER, read_only=True),
    ParameterSpec("method", "unicycle", "Estimator: unicycle (the paper's eq. (5)) or rolling (the "
                  "rolling-contact kinematics with pitch)", choices=ODOMETRY_METHODS, read_only=True),
    ParameterSpec("attitude", "auto", "Rolling: attitude from the IMU's orientation when it has one "
                  "(auto), only from it (imu), or from the gyro-accelerometer filter (filter)",
                  choices=ATTITUDE_SOURCES, read_only=True),
    ParameterSpec("rest_window", [], "Rolling: [begin, end] seconds after the first IMU sample while "
                  "the robot is known to be at rest, for the gyro-bias calibration (empty: never)", "s",
                  0.0, 600.0, length=2, read_only=True),
    *IMU_FIGURES,
    SIMULATOR["gravity"],
    ROLLING_RADIUS,
    ParameterSpec("publish_rate", 200.0, "Maximum odom publication rate", "Hz", 1.0, 10000.0),
    ParameterSpec("odom_frame", "odom", "Fixed frame (REP-105)"),
    ParameterSpec("base_frame", "base_link", "Body frame (REP-105)"),
)

NODES = {"simulator": SIMULATOR, "gait_controller": GAIT_CONTROLLER, "odometry": ODOMETRY}


def defaults(table: Mapping[str, ParameterSpec]) -> dict[str, Any]:
    return {name: (list(s.default) if isinstance(s.default, list) else s.default)
            for name, s in table.items()}


def yaml_reason(exc: Exception) -> str:
    """What a YAML error says, in one line (PyYAML's own text quotes the input over several)."""
    problem, mark = getattr(exc, "problem", None), getattr(exc, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    lines = str(exc).splitlines()
    return lines[0] if lines else type(exc).__name__


class RclLoader(yaml.SafeLoader):
    """PyYAML's safe loader with rcl's reading of plain scalars: ``1e9`` and ``1e-3`` are
    doubles (rcl's parser takes any plain scalar strtod reads whole), where YAML 1.1 wants a
    dot in the mantissa and calls them strings."""


RclLoader.add_implicit_resolver(  # type: ignore[no-untyped-call]
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def load_yaml(text: str) -> Any:
    """YAML as rcl reads parameter values (:class:`RclLoader`)."""
    return yaml.load(text, Loader=RclLoader)  # a SafeLoader subclass: no arbitrary objects


def parse_assignment(text: str) -> tuple[str, Any]:
    """``NAME:=VALUE`` with VALUE read as YAML (``1.5``, ``true``, ``[0, 1]``, ``gait2``)."""
    if ":=" not in text:
        raise ParameterValueError(f"expected NAME:=VALUE, got {text!r}")
    name, raw = text.split(":=", 1)
    name = name.strip()
    if not _PARAMETER_NAME.fullmatch(name):
        raise ParameterValueError(f"not a parameter name: {name!r} (NAME or node.NAME)")
    try:
        value = load_yaml(raw) if raw.strip() else ""
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of over 4300 digits
        raise ParameterValueError(f"cannot parse value of {name}: {yaml_reason(exc)}") from exc
    except RecursionError as exc:
        raise ParameterValueError(f"cannot parse value of {name}: nested too deeply") from exc
    return name, value


_PARAMETER_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)?")
"""A parameter name, or a node name and a parameter name joined by a dot."""

FileParameters = tuple[str, str | None, Mapping[str, Any]]
"""(origin, node, values): what a params file sets for one of the stack's nodes, or for every
node that declares each name (node None: a wildcard section)."""


def check_odometry(simulator: Mapping[str, Any], odometry: Mapping[str, Any]) -> None:
    """Refuse an odometry that cannot read the simulated IMU (ParameterValueError, the reason)."""
    if simulator["imu_orientation"] == "none" and odometry["method"] == "unicycle":
        raise ParameterValueError("eq. (5) needs the IMU's orientation: with imu_orientation:=none "
                                  "use method:=rolling")
    if simulator["imu_orientation"] == "none" and odometry["attitude"] == "imu":
        raise ParameterValueError("imu_orientation:=none leaves attitude:=imu nothing to read: set "
                                  "attitude:=auto or filter")


def resolve(
    assignments: Iterable[tuple[str, Any]],
    files: Iterable[FileParameters] = (),
) -> dict[str, dict[str, Any]]:
    """Per-node parameter values: defaults, then params files, then ``-p`` assignments.

    A ``-p`` name applies to every node that has it (``torque_limit`` is both the
    simulator's and the controller's limit); ``node.name:=value`` targets one node. A params
    file's values arrive already matched to the node they apply to (``rrrobot_bringup.config``
    reads files the way rcl does).

    Raises
    ------
    ParameterValueError
        For an unknown name or a bad value.
    """
    values = {node: defaults(table) for node, table in NODES.items()}

    def assign(node: str | None, name: str, value: Any, origin: str) -> None:
        targets = [node] if node else [n for n, t in NODES.items() if name in t]
        if node and node not in NODES:
            raise ParameterValueError(f"{origin}: unknown node {node!r}; nodes: {', '.join(NODES)}")
        if not targets or any(name not in NODES[t] for t in targets):
            known = sorted({n for t in NODES.values() for n in t})
            raise ParameterValueError(f"{origin}: unknown parameter {name!r}; known: {', '.join(known)}")
        for target in targets:
            values[target][name] = NODES[target][name].validate(value)

    for origin, node, params in files:
        for name, value in params.items():
            assign(node, name, value, origin)
    for name, value in assignments:
        node, _, short = name.rpartition(".")
        assign(node or None, short, value, f"-p {name}")
    check_odometry(values["simulator"], values["odometry"])
    return values


ROBOT_MARKERS = _table(
    ParameterSpec("marker_rate", 30.0, "Marker frames per second of sim time (decimation)", "Hz",
                  0.1, 1000.0, read_only=True),
    SIMULATOR["leg_length"],
    SIMULATOR["hip_offset"],
    ParameterSpec("hull_radius", 0.0, "Hull radius R drawn; 0: the hip offset b", "m",
                  0.0, 10.0, read_only=True),
)
"""The ``robot_markers`` node: started with the simulator's params file, it draws the robot
with the simulator's dimensions."""
