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

GAIN_PARAMETERS = frozenset({"kp", "kd", "torque_limit", "feedforward_inertia"})
GAIT3_PARAMETERS = frozenset({"amplitude", "frequency", "phase", "offset", "ramp_time"})


def gains(values: Mapping[str, Any]) -> PDGains:
    return PDGains(**{name: float(values[name]) for name in GAIN_PARAMETERS})


def gait3_settings(values: Mapping[str, Any]) -> Gait3Settings:
    return Gait3Settings(amplitude=values["amplitude"], frequency=values["frequency"],
                         phase=(values["phase"][0], values["phase"][1]),
                         offset=(values["offset"][0], values["offset"][1]),
                         ramp_time=values["ramp_time"])


def controller(values: Mapping[str, Any]) -> GaitController:
    return GaitController(values["gait"], cycles=values["cycles"], gait3=gait3_settings(values),
                          gains=gains(values), start_delay=float(values["start_delay"]),
                          library=library(values))


def library(values: Mapping[str, Any]) -> GaitLibrary:
    """The gait library the controller selects from: ``gait_path``, RRROBOT_GAIT_PATH, installed."""
    return GaitLibrary.default(values["gait_path"])


def gait(values: Mapping[str, Any]) -> Gait:
    """The gait the ``gait`` parameter names, built-in or from the library, as configured."""
    return make_named_gait(values["gait"], cycles=values["cycles"], gait3=gait3_settings(values),
                           library=library(values))
