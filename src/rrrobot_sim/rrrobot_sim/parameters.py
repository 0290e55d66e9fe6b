"""Physical parameters of RRRobot (docs/interface.md defaults, paper Sec. 3.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rrrobot_msgs_py.parameters import SIMULATOR


class ParameterError(ValueError):
    """A physical or numerical parameter is out of its valid range."""


@dataclass(frozen=True, kw_only=True)
class RobotParameters:
    """Mass and geometry of the point-mass model.

    Attributes
    ----------
    body_mass:
        m_m, each of the three body point masses (at B and at (0, +-b, 0)), kg.
    leg_mass:
        m_l, the point mass at the end of each leg, kg.
    leg_length:
        l, hip to leg mass, m.
    hip_offset:
        b, body centre to each hip along the body y axis, m.
    roll_damping:
        Viscous damping on the passive roll joint, N m s/rad (roll_yaw model only).
    yaw_damping:
        Viscous damping on the passive yaw joint, N m s/rad.
    """

    body_mass: float = SIMULATOR["body_mass"].default
    leg_mass: float = SIMULATOR["leg_mass"].default
    leg_length: float = SIMULATOR["leg_length"].default
    hip_offset: float = SIMULATOR["hip_offset"].default
    roll_damping: float = SIMULATOR["roll_damping"].default
    yaw_damping: float = SIMULATOR["yaw_damping"].default

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ParameterError(f"{field.name} must be a finite number, got {value!r}")
        for name in ("body_mass", "leg_mass", "leg_length", "hip_offset"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("roll_damping", "yaw_damping"):
            if getattr(self, name) < 0.0:
                raise ParameterError(f"{name} must be >= 0, got {getattr(self, name)}")

    @property
    def leg_inertia(self) -> float:
        """m_l l^2, the inertia of one leg about its hinge, kg m^2."""
        return self.leg_mass * self.leg_length**2
