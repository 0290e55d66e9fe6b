"""The leg drives of the hardware stand-in: a current-limited DC motor with back-EMF, and
joint friction.

A commanded torque is what the motor driver is asked for; what reaches the joint is less
when the motor runs fast. A DC motor on a voltage-limited driver can deliver, at speed w,

    -tau_max (1 + w / w_max)  <=  tau  <=  tau_max (1 - w / w_max),

also capped at +-tau_max by the current limit: full torque at stall, none at the no-load
speed w_max. So a leg driven by any command never runs faster than w_max (and one pushed
faster by the body is braked), which keeps the model physical and the integrator inside its
accuracy whatever arrives on ``joint_commands``. The driver re-evaluates this band at every
physics step (its current loop runs at least that fast).

Friction opposes the joint's motion: viscous (``damping`` w) plus Coulomb, smoothed as
``coulomb tanh(w / w_s)`` so that it is continuous at rest. Being applied as a held torque
over one physics step, the smoothing speed w_s is kept large enough for that explicit step to
be stable (see :meth:`LegDrive.friction`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rrrobot_msgs_py.parameters import SIMULATOR

COULOMB_SMOOTHING_SPEED = 0.01
"""Speed below which Coulomb friction fades linearly to zero, rad/s (at least)."""


@dataclass(frozen=True, kw_only=True)
class LegDrive:
    """Motor and joint-friction parameters, the same for both legs.

    Attributes
    ----------
    torque_limit:
        Current limit: the largest torque at any speed (the stall torque), N m.
    max_speed:
        No-load speed w_max: the motor cannot drive the leg faster, rad/s.
    damping:
        Viscous joint friction, N m s/rad.
    coulomb:
        Coulomb (dry) joint friction, N m.
    """

    torque_limit: float = SIMULATOR["torque_limit"].default
    max_speed: float = SIMULATOR["max_leg_speed"].default
    damping: float = SIMULATOR["joint_damping"].default
    coulomb: float = SIMULATOR["joint_friction"].default

    def __post_init__(self) -> None:
        for name in ("torque_limit", "max_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        for name in ("damping", "coulomb"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")

    def limit(self, command: float) -> float:
        """The command within the current limit (what the driver accepts), N m."""
        return min(max(command, -self.torque_limit), self.torque_limit)

    def motor_torque(self, command: float, speed: float) -> float:
        """The torque the motor delivers at ``speed`` (rad/s) for a limited ``command``, N m."""
        return motor_torque(command, speed, self.torque_limit, self.max_speed)

    def smoothing_speed(self, step: float, inertia: float) -> float:
        """w_s of the smoothed Coulomb friction for explicit steps of ``step`` s on a joint of
        ``inertia`` kg m^2, rad/s (see :func:`smoothing_speed`)."""
        return smoothing_speed(self.coulomb, step, inertia)

    def friction(self, speed: float, step: float, inertia: float) -> float:
        """Friction torque at ``speed`` (rad/s) held over one step (see
        :meth:`smoothing_speed`), N m."""
        return friction(speed, self.damping, self.coulomb, self.smoothing_speed(step, inertia))


# The drive's formulas as plain functions of floats: LegDrive's methods and the compiled
# closed loop (rrrobot_sim.kernels compiles these very functions) share them.

def motor_torque(command: float, speed: float, torque_limit: float, max_speed: float) -> float:
    """The torque within the torque-speed band at ``speed`` for a limited ``command``, N m."""
    upper = min(torque_limit, torque_limit * (1.0 - speed / max_speed))
    lower = max(-torque_limit, -torque_limit * (1.0 + speed / max_speed))
    return min(max(command, lower), upper)


def smoothing_speed(coulomb: float, step: float, inertia: float) -> float:
    """w_s of the smoothed Coulomb friction for explicit steps of ``step`` s, rad/s.

    Near rest the smoothed term acts like a damping of coulomb / w_s; held over a step it
    is stable while that damping times step / inertia stays below 2, so w_s is at least
    coulomb step / inertia (a gain of 1: friction stops a slow joint within one step, it
    never reverses it).
    """
    return max(COULOMB_SMOOTHING_SPEED, coulomb * step / inertia)


def friction(speed: float, damping: float, coulomb: float, smoothing: float) -> float:
    """Viscous plus smoothed Coulomb friction torque at ``speed`` (rad/s), N m."""
    return -damping * speed - coulomb * math.tanh(speed / smoothing)
