"""The rolling model: the robot on its round hull, rolling without slip on the floor.

Conventions are docs/interface.md's ("The rolling model"). The state is (q, u) with
q = (x, y, roll, pitch, yaw, phi1, phi2) and the independent speeds
u = (roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate); x and y follow from the
rolling constraint v_B = omega x (R e_z). The equations M(q) u_dot = F(q, u, tau) are
Kane's, derived in ``rrrobot_sim.derive.rolling`` and emitted by ``tools/generate_rolling.py``
twice: as pure Python (``_generated_rolling``, the readable reference) and compiled with
numba (``_generated_rolling_numba``, the integrator's hot path: about 60x faster).

Besides the dynamics, this module watches the model's assumptions (:class:`ContactWatch`):
the floor must push (no lift-off), the hull's rim must stay off the floor (tilt < 90 deg),
the legs must stay above the floor, and the friction the rolling needs is compared with the
floor's ``friction_coefficient``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from rrrobot_msgs_py.parameters import SIMULATOR
from rrrobot_sim import _generated_rolling as reference
from rrrobot_sim.parameters import ParameterError, RobotParameters

COORDINATES = ("x", "y", "roll", "pitch", "yaw", "phi1", "phi2")
SPEEDS = ("roll_rate", "pitch_rate", "yaw_rate", "phi1_rate", "phi2_rate")
STATE_SIZE = len(COORDINATES) + len(SPEEDS)
HEMISPHERE_COM_DEPTH = 3.0 / 8.0
"""Depth of a solid hemisphere's centre of mass below its flat face, in radii."""
HEMISPHERE_INERTIA = (83.0 / 320.0, 83.0 / 320.0, 2.0 / 5.0)
"""A solid hemisphere's inertia about its centre of mass, in units of m R^2 (x, y, z)."""

IDEAL_DRIVE = (1e12, 1e12, 0.0, 0.0, 1.0)
"""(torque_limit, max_speed, damping, coulomb, smoothing) of a drive that applies any command."""

State = tuple[float, ...]
"""(x, y, roll, pitch, yaw, phi1, phi2, roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate)."""


@dataclass(frozen=True, kw_only=True)
class RollingParameters:
    """The rolling model's parameters on top of the point masses.

    Attributes
    ----------
    robot:
        Point masses, geometry, roll and yaw damping.
    hull_radius:
        R, radius of the spherical underside centred at B, m (None: the hip offset b).
    hull_mass:
        m_h, kg.
    hull_com_depth:
        d_h, depth of the hull's centre of mass below B, m (None: 3R/8, a solid hemisphere).
    hull_inertia:
        (Ixx, Iyy, Izz) about the hull's centre of mass in base_link axes, kg m^2
        (None: a solid hemisphere's, (83/320, 83/320, 2/5) m_h R^2).
    gravity:
        g, m/s^2, along -z.
    pitch_damping:
        Viscous torque about the body y axis per body pitch rate, N m s/rad.
    friction_coefficient:
        The floor's static friction coefficient; rolling needing more is warned about.
    """

    robot: RobotParameters = field(default_factory=RobotParameters)
    hull_radius: float | None = None
    hull_mass: float = SIMULATOR["hull_mass"].default
    hull_com_depth: float | None = None
    hull_inertia: tuple[float, float, float] | None = None
    gravity: float = SIMULATOR["gravity"].default
    pitch_damping: float = SIMULATOR["pitch_damping"].default
    friction_coefficient: float = SIMULATOR["friction_coefficient"].default

    def __post_init__(self) -> None:
        radius = self.robot.hip_offset if self.hull_radius is None else self.hull_radius
        depth = HEMISPHERE_COM_DEPTH * radius if self.hull_com_depth is None else self.hull_com_depth
        inertia: tuple[float, ...] = (
            tuple(k * self.hull_mass * radius**2 for k in HEMISPHERE_INERTIA)
            if self.hull_inertia is None else tuple(self.hull_inertia))
        # Frozen, but the defaults depend on other fields: resolve them once, here.
        object.__setattr__(self, "hull_radius", radius)
        object.__setattr__(self, "hull_com_depth", depth)
        object.__setattr__(self, "hull_inertia", inertia)
        values = {"hull_radius": radius, "hull_mass": self.hull_mass, "hull_com_depth": depth,
                  "gravity": self.gravity, "pitch_damping": self.pitch_damping,
                  "friction_coefficient": self.friction_coefficient}
        for name, value in values.items():
            if not math.isfinite(value):
                raise ParameterError(f"{name} must be a finite number, got {value!r}")
        for name in ("hull_radius", "hull_mass", "gravity", "friction_coefficient"):
            if values[name] <= 0.0:
                raise ParameterError(f"{name} must be > 0, got {values[name]}")
        if self.pitch_damping < 0.0:
            raise ParameterError(f"pitch_damping must be >= 0, got {self.pitch_damping}")
        if not abs(depth) < radius:
            raise ParameterError(f"hull_com_depth must lie inside the hull (|d| < {radius:g} m), "
                                 f"got {depth}")
        if len(inertia) != 3 or not all(math.isfinite(i) and i > 0.0 for i in inertia):
            raise ParameterError(f"hull_inertia must be three positive numbers, got {inertia}")
        ixx, iyy, izz = inertia
        if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
            raise ParameterError(f"hull_inertia {inertia} violates the triangle inequality")

    @property
    def leg_inertia(self) -> float:
        """m_l l^2, one leg about its hinge, kg m^2."""
        return self.robot.leg_inertia

    @property
    def radius(self) -> float:
        """R, m (resolved)."""
        assert self.hull_radius is not None
        return self.hull_radius

    @property
    def generated(self) -> tuple[float, ...]:
        """The ``parameters`` tuple of the generated code (see rrrobot_sim.derive.rolling)."""
        p = self.robot
        assert self.hull_com_depth is not None and self.hull_inertia is not None
        return (p.body_mass, p.leg_mass, p.leg_length, p.hip_offset, self.radius, self.hull_mass,
                self.hull_com_depth, *self.hull_inertia, self.gravity,
                p.roll_damping, self.pitch_damping, p.yaw_damping)


def _floats(state: Sequence[float]) -> tuple[float, ...]:
    """``state`` as a tuple of floats, cheaply when it already holds only floats."""
    values = tuple(state)
    if all(type(v) is float for v in values):
        return values
    return tuple(float(v) for v in values)


def _compiled() -> Any:
    # numba compiles (or loads its cache) on first use: only runs of this model pay for it.
    from rrrobot_sim import _generated_rolling_numba

    return _generated_rolling_numba


@dataclass(frozen=True)
class Observation:
    """What the model says about one state under the applied torques (SI units).

    Attributes
    ----------
    derivative:
        (x_dot, y_dot, u_dot): m/s, then rad/s^2.
    contact_force:
        The floor's force on the robot in base_link, N.
    specific_force:
        An accelerometer at B in base_link, R^T (a_B + g e_z), m/s^2: (0, 0, +g) at rest, level.
    leg_heights:
        Each leg mass's height above the floor, m.
    """

    derivative: State
    contact_force: tuple[float, float, float]
    specific_force: tuple[float, float, float]
    leg_heights: tuple[float, float]


class RollingModel:
    """The rolling model with fixed parameters.

    Parameters
    ----------
    parameters:
        Masses, geometry, damping, gravity and friction.
    compiled:
        Integrate with the numba kernel (default) or the pure-Python reference.
    """

    name = "rolling"
    coordinates = COORDINATES
    speeds = SPEEDS

    dof = len(COORDINATES)
    """Entries of q; the speeds u follow it in the state."""

    def __init__(self, parameters: RollingParameters | None = None, *, initial_pitch: float | None = None,
                 compiled: bool = True) -> None:
        self.parameters = parameters or RollingParameters()
        if initial_pitch is not None and not abs(initial_pitch) < math.pi / 2:
            raise ParameterError(f"initial_pitch must lie within +-pi/2 (the rim), got {initial_pitch}")
        self.initial_pitch = initial_pitch
        self._p = self.parameters.generated
        self.compiled = compiled
        self.kernel_parameters = np.array(self._p, dtype=np.float64)
        """The ``parameters`` array of the compiled kernels (rrrobot_sim.kernels)."""
        self._parameters: tuple[float, ...] | NDArray[np.float64] = (
            self.kernel_parameters if compiled else self._p)
        kernel = _compiled() if compiled else reference
        self._derivative: Callable[..., State] = kernel.rolling_derivative
        self._observation: Callable[..., State] = kernel.rolling_observation

    def rk4_steps(self, state: Sequence[float], tau1: float, tau2: float, h: float, count: int,
                  torque_limit: float, max_speed: float, damping: float, coulomb: float,
                  smoothing: float) -> tuple[State, float, float]:
        """``count`` RK4 steps of ``h`` s with the leg commands (N m) held, the legs driven as
        in :class:`rrrobot_sim.actuator.LegDrive`: (state, sums of the delivered torques)."""
        # Floats in, always: numba compiles a new specialization for every argument type.
        arguments = (float(tau1), float(tau2), float(h), int(count), float(torque_limit),
                     float(max_speed), float(damping), float(coulomb), float(smoothing))
        if not self.compiled:
            x, delivered1, delivered2 = reference.rolling_rk4_steps(_floats(state), *arguments, self._p)
            return tuple(x), float(delivered1), float(delivered2)
        array = np.array(state, dtype=np.float64)
        delivered1, delivered2 = _compiled().rolling_rk4_steps(array, *arguments, self.kernel_parameters)
        return tuple(array.tolist()), float(delivered1), float(delivered2)

    def integrate(self, state: Sequence[float], tau1: float, tau2: float, h: float, count: int) -> State:
        """The state after ``count`` RK4 steps with the torques applied as given (ideal motors)."""
        return self.rk4_steps(state, tau1, tau2, h, count, *IDEAL_DRIVE)[0]

    def derivative(self, state: Sequence[float], tau1: float, tau2: float) -> State:
        """(x_dot, y_dot, u_dot) at ``state``: m/s, then rad/s^2."""
        return tuple(self._derivative(*(float(v) for v in state), float(tau1), float(tau2),
                                      self._parameters))

    def rest_state(self, legs: tuple[float, float], pitch: float | None = None) -> State:
        """At rest at the origin, level in roll and yaw; pitch as given, else ``initial_pitch``,
        else the static equilibrium of the rigid pose."""
        if pitch is None:
            pitch = self.initial_pitch if self.initial_pitch is not None else self.equilibrium_pitch(legs)
        return (0.0, 0.0, 0.0, pitch, 0.0, legs[0], legs[1], 0.0, 0.0, 0.0, 0.0, 0.0)

    def mass_moment(self, legs: tuple[float, float]) -> tuple[float, float, float]:
        """c = sum m r over every mass in base_link for this leg pose, kg m."""
        p = self.parameters
        r = p.robot
        assert p.hull_com_depth is not None
        cx = r.leg_mass * r.leg_length * (math.cos(legs[0]) + math.cos(legs[1]))
        cz = (r.leg_mass * r.leg_length * (math.sin(legs[0]) + math.sin(legs[1]))
              - p.hull_mass * p.hull_com_depth)
        return (cx, 0.0, cz)

    def equilibrium_pitch(self, legs: tuple[float, float]) -> float:
        """atan2(c_x, -c_z): the pitch that puts the centre of mass straight below B, rad."""
        cx, _, cz = self.mass_moment(legs)
        return math.atan2(cx, -cz)

    def legs(self, x: Sequence[float]) -> tuple[float, float]:
        """The leg entries, last in q, in u and in a whole state: (phi1, phi2) of q, the leg
        rates of u or of a state."""
        return (x[-2], x[-1])

    # -- quantities for outputs, diagnostics and tests ------------------------------------------

    def energy(self, state: Sequence[float]) -> tuple[float, float]:
        """(kinetic, potential) energy, J."""
        kinetic, potential = reference.rolling_energy(*state, self._p)
        return float(kinetic), float(potential)

    def observe(self, state: Sequence[float], tau1: float, tau2: float) -> Observation:
        """Accelerations, contact force, accelerometer and leg heights at ``state`` under the
        applied leg torques (N m), in one call of the generated code."""
        v = self._observation(*_floats(state), float(tau1), float(tau2), self._parameters)
        return Observation(derivative=tuple(v[:7]), contact_force=(v[7], v[8], v[9]),
                           specific_force=(v[10], v[11], v[12]), leg_heights=(v[13], v[14]))

    def body_angular_velocity(self, state: Sequence[float]) -> tuple[float, float, float]:
        """omega in base_link, rad/s."""
        return body_angular_velocity(state[2], state[3], state[7], state[8], state[9])

    def velocity(self, state: Sequence[float]) -> tuple[float, float]:
        """(x_dot, y_dot) of B in the world, m/s: the rolling constraint."""
        wx, wy, _ = world_angular_velocity(*state[2:5], *state[7:10])
        radius = self.parameters.radius
        return (radius * wy, -radius * wx)

    def rest_equivalent_position(self, state: Sequence[float], reference_pitch: float) -> tuple[float, float]:
        """:func:`rest_equivalent_xy` of a state, m."""
        x, y = rest_equivalent_xy(float(state[0]), float(state[1]), float(state[2]), float(state[3]),
                                  float(state[4]), self.parameters.radius, reference_pitch)
        return float(x), float(y)


FloatOrArray = TypeVar("FloatOrArray", float, NDArray[np.float64])


def rest_equivalent_xy(x: FloatOrArray, y: FloatOrArray, roll: FloatOrArray, pitch: FloatOrArray,
                             yaw: FloatOrArray, radius: float,
                             reference_pitch: float) -> tuple[FloatOrArray, FloatOrArray]:
    """Where B would be after rolling back, to first order, to roll 0 and ``reference_pitch``.

    x - R[(p - p0) cos(yaw) + roll sin(yaw) cos(p)], y - R[(p - p0) sin(yaw) - roll cos(yaw) cos(p)]:
    the reversible rocking stripped from the net locomotion, m (floats or arrays alike).
    """
    dp = pitch - reference_pitch
    c, s, cp = np.cos(yaw), np.sin(yaw), np.cos(pitch)
    return (x - radius * (dp * c + roll * s * cp), y - radius * (dp * s - roll * c * cp))


def body_angular_velocity(roll: float, pitch: float, roll_rate: float, pitch_rate: float,
                          yaw_rate: float) -> tuple[float, float, float]:
    """Angular velocity of R = Rz(yaw) Ry(pitch) Rx(roll) in base_link, rad/s."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return (roll_rate - yaw_rate * sp, pitch_rate * cr + yaw_rate * sr * cp,
            -pitch_rate * sr + yaw_rate * cr * cp)


def world_angular_velocity(roll: float, pitch: float, yaw: float, roll_rate: float, pitch_rate: float,
                           yaw_rate: float) -> tuple[float, float, float]:
    """Angular velocity of R in world axes, rad/s."""
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return (roll_rate * cp * cy - pitch_rate * sy, roll_rate * cp * sy + pitch_rate * cy,
            yaw_rate - roll_rate * sp)


def up_in_body(roll: float, pitch: float) -> tuple[float, float, float]:
    """R^T e_z, the world vertical in base_link."""
    cp = math.cos(pitch)
    return (-math.sin(pitch), math.sin(roll) * cp, math.cos(roll) * cp)


def tilt(roll: float, pitch: float) -> float:
    """Angle between the body z axis and the vertical, rad; the hull's rim touches at pi/2."""
    return math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))


def rotate_to_body(roll: float, pitch: float, yaw: float, v: Sequence[float]) -> tuple[float, float, float]:
    """R^T v for a world vector v."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    # Undo yaw, then pitch, then roll.
    a = (cy * v[0] + sy * v[1], -sy * v[0] + cy * v[1], v[2])
    b = (cp * a[0] - sp * a[2], a[1], sp * a[0] + cp * a[2])
    return (b[0], cr * b[1] + sr * b[2], -sr * b[1] + cr * b[2])


def contact_figures(roll: float, pitch: float, fx: float, fy: float, fz: float) -> tuple[float, float, float]:
    """(normal, tangential, tilt) of the floor's force (fx, fy, fz) in base_link (N, N, rad):
    what :class:`ContactWatch` checks (the compiled closed loop compiles this function)."""
    # up_in_body and tilt, spelled out: a compiled function calls only compiled functions.
    cp = math.cos(pitch)
    normal = fx * -math.sin(pitch) + fy * (math.sin(roll) * cp) + fz * (math.cos(roll) * cp)
    tangential = math.sqrt(max(0.0, fx * fx + fy * fy + fz * fz - normal * normal))
    return normal, tangential, math.acos(max(-1.0, min(1.0, math.cos(roll) * cp)))


def assumption_broken(time: float, normal: float, angle: float, clearance1: float,
                      clearance2: float) -> str | None:
    """What breaks the model at ``time`` s (lift-off, the rim on the floor, a leg through it:
    :func:`contact_figures`' normal force and tilt, the legs' clearance), or None."""
    if not normal > 0.0:
        return f"lift-off at t = {time:.3f} s: the floor would have to pull (normal force {normal:.3g} N)"
    if angle >= math.pi / 2:
        return (f"tip-over at t = {time:.3f} s: tilt {math.degrees(angle):.1f} deg puts the hull's rim "
                "on the floor")
    clearance = (clearance1, clearance2)
    low = min(range(2), key=lambda k: clearance[k])
    if clearance[low] <= 0.0:
        return (f"leg {low + 1} through the floor at t = {time:.3f} s "
                f"(its mass {-clearance[low] * 1e3:.1f} mm below)")
    return None


class AssumptionError(RuntimeError):
    """The rolling model no longer describes the robot: lift-off, tip-over, a leg in the floor."""


@dataclass(frozen=True)
class ContactReport:
    """The model's assumptions at one instant (SI units).

    ``friction_ratio`` is |F_t| / F_n, what the no-slip rolling asks of the floor;
    ``tilt`` the angle of the body z axis from the vertical; ``clearance`` each leg mass's
    height above the floor.
    """

    time: float
    normal_force: float
    friction_ratio: float
    tilt: float
    clearance: tuple[float, float]
    friction_exceeded: bool


class ContactWatch:
    """Checks each state against the model's assumptions; the node and the offline run share it.

    :meth:`check` raises :class:`AssumptionError` (saying which and when) for lift-off,
    a tilt reaching the rim, or a leg mass at or below the floor; a friction need above
    ``friction_coefficient`` is only flagged (the run goes on, the caller warns once per
    episode). ``worst_friction_ratio`` keeps the largest ratio seen.
    """

    def __init__(self, model: RollingModel) -> None:
        self.model = model
        self.worst_friction_ratio = 0.0
        self.friction_warnings = 0
        self._exceeding = False

    def check(self, time: float, state: Sequence[float], observation: Observation) -> ContactReport:
        """The report at ``state`` from the model's ``observation`` of it."""
        fx, fy, fz = observation.contact_force
        normal, tangential, angle = contact_figures(state[2], state[3], fx, fy, fz)
        clearance = observation.leg_heights
        broken = assumption_broken(time, normal, angle, *clearance)
        if broken is not None:
            raise AssumptionError(broken)
        ratio = tangential / normal
        self.worst_friction_ratio = max(self.worst_friction_ratio, ratio)
        exceeded = ratio > self.model.parameters.friction_coefficient
        if exceeded and not self._exceeding:
            self.friction_warnings += 1
        self._exceeding = exceeded
        return ContactReport(time=time, normal_force=normal, friction_ratio=ratio, tilt=angle,
                             clearance=clearance, friction_exceeded=exceeded)
