"""PD tracking law for the two leg joints (time and state are arguments)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rrrobot_gaits.gaits import GaitError, LegReference
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER


@dataclass(frozen=True, kw_only=True)
class PDGains:
    """Gains of :class:`PDController`.

    Attributes
    ----------
    kp:
        Proportional gain, N m/rad.
    kd:
        Derivative gain, N m s/rad.
    torque_limit:
        Symmetric limit on each output torque, N m.
    feedforward_inertia:
        Inertia multiplying the reference acceleration as feed-forward, kg m^2; 0 disables
        it. The default is the leg's own inertia m_l l^2 at the default mass and length.
    """

    kp: float = GAIT_CONTROLLER["kp"].default
    kd: float = GAIT_CONTROLLER["kd"].default
    torque_limit: float = GAIT_CONTROLLER["torque_limit"].default
    feedforward_inertia: float = GAIT_CONTROLLER["feedforward_inertia"].default

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "torque_limit", "feedforward_inertia"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise GaitError(f"{name} must be finite and >= 0, got {value}")
        if self.torque_limit == 0.0:
            raise GaitError("torque_limit must be > 0")


class PDController:
    """tau = kp (phi_ref - phi) + kd (phi_dot_ref - phi_dot) + I_ff phi_ddot_ref, limited."""

    def __init__(self, gains: PDGains | None = None) -> None:
        self.gains = gains or PDGains()

    def compute(
        self,
        reference: LegReference,
        position: tuple[float, float],
        velocity: tuple[float, float],
    ) -> tuple[float, float]:
        """Torques (N m) for the legs at ``position`` (rad), ``velocity`` (rad/s)."""
        g = self.gains
        out = []
        for ref, ref_rate, ref_acc, pos, vel in zip(
            reference.position, reference.velocity, reference.acceleration, position, velocity,
            strict=True,
        ):
            out.append(pd_torque(g.kp, g.kd, g.feedforward_inertia, g.torque_limit, ref, ref_rate,
                                 ref_acc, pos, vel))
        return (out[0], out[1])


def pd_torque(kp: float, kd: float, feedforward_inertia: float, torque_limit: float, reference: float,
              reference_rate: float, reference_acceleration: float, position: float,
              velocity: float) -> float:
    """One joint's PD torque, N m: a plain function of floats, so that the compiled closed
    loop (rrrobot_bringup.closed_loop) compiles this very formula."""
    tau = (kp * (reference - position) + kd * (reference_rate - velocity)
           + feedforward_inertia * reference_acceleration)
    return min(max(tau, -torque_limit), torque_limit)
