"""The gait controller's ROS parameters (``rrrobot_msgs_py.parameters.GAIT_CONTROLLER`` names)
turned into its cores: the one place that maps those names to typed arguments, for the node
and the offline runner alike."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import Gait, Gait3Settings
from rrrobot_gaits.library import GaitLibrary, make_named_gait
from rrrobot_gaits.pd import PDGains
from rrrobot_gaits.steering import GaitMotion, Steering, SteeringSettings

GAIN_PARAMETERS = frozenset({"kp", "kd", "torque_limit", "feedforward_inertia"})
GAIT3_PARAMETERS = frozenset({"amplitude", "frequency", "phase", "offset", "ramp_time"})
STEERING_PARAMETERS = frozenset({"cmd_vel_timeout", "heading_hysteresis", "turn_threshold",
                                 "goal_tolerance", "settle_tolerance", "radius"})


def gains(values: Mapping[str, Any]) -> PDGains:
    return PDGains(**{name: float(values[name]) for name in GAIN_PARAMETERS})


def gait3_settings(values: Mapping[str, Any]) -> Gait3Settings:
    return Gait3Settings(amplitude=values["amplitude"], frequency=values["frequency"],
                         phase=(values["phase"][0], values["phase"][1]),
                         offset=(values["offset"][0], values["offset"][1]),
                         ramp_time=values["ramp_time"])


def controller(values: Mapping[str, Any], gait_library: GaitLibrary | None = None) -> GaitController:
    """The controller ``values`` configure, selecting from ``gait_library`` (default: :func:`library`)."""
    return GaitController(values["gait"], cycles=values["cycles"], gait3=gait3_settings(values),
                          gains=gains(values), start_delay=float(values["start_delay"]),
                          library=library(values) if gait_library is None else gait_library)


def library(values: Mapping[str, Any]) -> GaitLibrary:
    """The gait library the controller selects from: ``gait_path``, RRROBOT_GAIT_PATH, installed."""
    return GaitLibrary.default(values["gait_path"])


def gait(values: Mapping[str, Any], gait_library: GaitLibrary | None = None) -> Gait:
    """The gait the ``gait`` parameter names, built-in or from ``gait_library`` (default: the
    configured :func:`library`)."""
    return make_named_gait(values["gait"], cycles=values["cycles"], gait3=gait3_settings(values),
                           library=library(values) if gait_library is None else gait_library)


def motions(gait_library: GaitLibrary) -> tuple[GaitMotion, ...]:
    """What each library gait with measured performance does: the steering's choices."""
    return tuple(GaitMotion(f.name, f.gait.period, f.performance.velocity, f.performance.yaw_rate,
                            f.performance.objective.startswith("turn") if f.performance.objective else None)
                 for f in gait_library.with_performance() if f.performance is not None)


def steering_settings(values: Mapping[str, Any]) -> SteeringSettings:
    return SteeringSettings(**{name: float(values[name]) for name in STEERING_PARAMETERS})


def steering(values: Mapping[str, Any], gait_library: GaitLibrary) -> Steering | None:
    """The steering over the library's measured gaits, with the ``goal`` parameter's goal set;
    None when no library gait carries a measured motion (cmd_vel and goals are then refused)."""
    choices = motions(gait_library)
    if not any(m.speed > 0.0 or m.yaw_rate != 0.0 for m in choices):
        return None
    result = Steering(choices, steering_settings(values))
    if values["goal"]:
        result.set_goal(values["goal"][0], values["goal"][1])
    return result
