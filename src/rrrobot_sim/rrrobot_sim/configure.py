"""The simulator's ROS parameters (``rrrobot_msgs_py.parameters.SIMULATOR`` names) turned into
its cores: the one place that maps those names to typed arguments, for the node and the
offline runner alike."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from rrrobot_msgs_py import conversions
from rrrobot_msgs_py.messages import ImuMsg
from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.imu import ImuSensor
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.rolling import RollingModel, RollingParameters
from rrrobot_sim.simulation import Simulation, SimulationState

DRIVE_PARAMETERS = {"torque_limit": "torque_limit", "max_leg_speed": "max_speed",
                    "joint_damping": "damping", "joint_friction": "coulomb"}
"""Simulator parameter -> LegDrive field."""
ROBOT_PARAMETERS = frozenset(f.name for f in fields(RobotParameters))
"""Simulator parameters that are RobotParameters fields of the same name."""
ROLLING_PARAMETERS = frozenset({"hull_radius", "hull_mass", "hull_com_depth", "hull_inertia", "gravity",
                                "pitch_damping", "initial_pitch", "friction_coefficient"})
"""Simulator parameters of the rolling model only."""


def robot_parameters(values: Mapping[str, Any]) -> RobotParameters:
    return RobotParameters(**{name: float(values[name]) for name in ROBOT_PARAMETERS})


def rolling_parameters(values: Mapping[str, Any]) -> RollingParameters:
    """0 and empty mean docs/interface.md's derived defaults (R = b, d_h = 3R/8, a hemisphere's inertia)."""
    inertia = values["hull_inertia"]
    return RollingParameters(
        robot=robot_parameters(values),
        hull_radius=float(values["hull_radius"]) or None,
        hull_mass=float(values["hull_mass"]),
        hull_com_depth=float(values["hull_com_depth"]) or None,
        hull_inertia=(float(inertia[0]), float(inertia[1]), float(inertia[2])) if inertia else None,
        gravity=float(values["gravity"]),
        pitch_damping=float(values["pitch_damping"]),
        friction_coefficient=float(values["friction_coefficient"]),
    )


def model(values: Mapping[str, Any]) -> Model | RollingModel:
    if values["model"] == "rolling":
        pitch = values["initial_pitch"]
        return RollingModel(rolling_parameters(values), initial_pitch=float(pitch[0]) if pitch else None)
    return Model(values["model"], robot_parameters(values))


def leg_drive(values: Mapping[str, Any]) -> LegDrive:
    return LegDrive(**{field: float(values[name]) for name, field in DRIVE_PARAMETERS.items()})


def simulation(values: Mapping[str, Any], initial_legs: tuple[float, float], *,
               wait_for_kernel: bool = True) -> Simulation:
    return Simulation(model(values), physics_rate=values["physics_rate"], drive=leg_drive(values),
                      initial_legs=initial_legs, wait_for_kernel=wait_for_kernel)


def imu_message(sensor: ImuSensor, state: SimulationState) -> ImuMsg:
    """What the IMU publishes at ``state``: one sample of its noise, as sensor_msgs/Imu."""
    r = sensor.read((state.roll, state.pitch, state.yaw), state.angular_velocity, state.specific_force)
    return conversions.imu(state.time_ns, state.roll, state.yaw, r.angular_velocity, pitch=state.pitch,
                           specific_force=r.specific_force, orientation_provided=r.orientation_provided,
                           angular_velocity_variance=r.angular_velocity_variance,
                           linear_acceleration_variance=r.linear_acceleration_variance)
