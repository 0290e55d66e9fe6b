"""The rolling model's equations of motion, derived twice by independent routes.

Geometry and conventions are docs/interface.md's ("The rolling model"): the body's underside is a
sphere of radius R (``hull_radius``) centred at B, rolling without slip on the floor z = 0
under gravity; q = (x, y, roll, pitch, yaw, phi1, phi2) with attitude
R = Rz(yaw) Ry(pitch) Rx(roll); the no-slip constraint v_B = omega x (R e_z) (omega the
world angular velocity, R the radius, e_z the world vertical; the contact point is
B - R e_z). Masses: m_m at B and at (0, +-b, 0), leg masses m_l at hip + l (cos phi, 0,
sin phi), and the hull, mass m_h at (0, 0, -d) with inertia diag(Ixx, Iyy, Izz) about that
centre in body axes.

1. :func:`embedded` -- Kane's equations (Lagrange-d'Alembert with the constraint in the
   velocities) in the independent speeds u = (roll_rate, pitch_rate, yaw_rate, phi1_rate,
   phi2_rate): M(q) u_dot = F(q, u, tau), with q_dot = K(q) u. Everything is written in
   body components. The velocity of B in body axes is omega_b x (R g_b), g_b = R^T e_z the
   world vertical seen from the body, so no equation depends on x, y or yaw.
2. :func:`multiplier_form` -- Lagrange's equations in eight world coordinates
   (x, y, z, roll, pitch, yaw, phi1, phi2) with a multiplier for each component of the
   contact point's velocity, which must vanish: M8 q_ddot + h8 = Q8 + A^T lambda,
   A q_dot = 0. The multipliers are the contact force on the body, in world axes.

The trap the second route guards against: putting q_dot = K u into the Lagrangian and then
applying the ordinary Euler-Lagrange equations to the reduced Lagrangian (:func:`naive_bias`)
is wrong for a nonholonomic constraint, yet it conserves energy as well as the right
equations do, so only an independent formulation can tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

x, y, z, roll, pitch, yaw, phi1, phi2 = sp.symbols("x y z roll pitch yaw phi1 phi2")
roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate = sp.symbols(
    "roll_rate pitch_rate yaw_rate phi1_rate phi2_rate")
x_rate, y_rate, z_rate = sp.symbols("x_rate y_rate z_rate")
accelerations = sp.symbols("roll_acc pitch_acc yaw_acc phi1_acc phi2_acc")

body_mass, leg_mass, leg_length, hip_offset = sp.symbols(
    "body_mass leg_mass leg_length hip_offset", positive=True)
hull_radius, hull_mass, hull_com_depth = sp.symbols(
    "hull_radius hull_mass hull_com_depth", positive=True)
hull_ixx, hull_iyy, hull_izz, gravity = sp.symbols(
    "hull_ixx hull_iyy hull_izz gravity", positive=True)
roll_damping, pitch_damping, yaw_damping = sp.symbols(
    "roll_damping pitch_damping yaw_damping", nonnegative=True)
tau1, tau2 = sp.symbols("tau1 tau2")

COORDINATES = (x, y, roll, pitch, yaw, phi1, phi2)
"""q, in the order of docs/interface.md."""
SPEEDS = (roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate)
"""u, the independent speeds: the attitude's Euler-angle rates and the leg rates."""
PARAMETERS = (body_mass, leg_mass, leg_length, hip_offset, hull_radius, hull_mass,
              hull_com_depth, hull_ixx, hull_iyy, hull_izz, gravity)
"""Mass and geometry, in the argument order of the generated code."""
DAMPING = (roll_damping, pitch_damping, yaw_damping)
TORQUES = (tau1, tau2)

_SHAPE = ((roll, roll_rate), (pitch, pitch_rate), (phi1, phi1_rate), (phi2, phi2_rate))
"""The coordinates body-frame quantities depend on, with their rates."""


def rotation(roll_: sp.Expr, pitch_: sp.Expr, yaw_: sp.Expr) -> sp.Matrix:
    """R = Rz(yaw) Ry(pitch) Rx(roll): base_link to world."""
    return sp.rot_axis3(-yaw_) * sp.rot_axis2(-pitch_) * sp.rot_axis1(-roll_)


def body_angular_velocity() -> sp.Matrix:
    """omega_b, the angular velocity of R in base_link, from the Euler-angle rates."""
    return sp.Matrix([
        roll_rate - yaw_rate * sp.sin(pitch),
        pitch_rate * sp.cos(roll) + yaw_rate * sp.sin(roll) * sp.cos(pitch),
        -pitch_rate * sp.sin(roll) + yaw_rate * sp.cos(roll) * sp.cos(pitch),
    ])


def world_angular_velocity() -> sp.Matrix:
    """omega in world axes: yaw_rate e_z + pitch_rate Rz e_y + roll_rate Rz Ry e_x."""
    return sp.Matrix([
        roll_rate * sp.cos(pitch) * sp.cos(yaw) - pitch_rate * sp.sin(yaw),
        roll_rate * sp.cos(pitch) * sp.sin(yaw) + pitch_rate * sp.cos(yaw),
        yaw_rate - roll_rate * sp.sin(pitch),
    ])


def up_in_body() -> sp.Matrix:
    """g_b = R^T e_z, the world vertical in base_link (depends on roll and pitch only)."""
    return sp.Matrix([-sp.sin(pitch), sp.sin(roll) * sp.cos(pitch), sp.cos(roll) * sp.cos(pitch)])


def point_masses() -> list[tuple[sp.Expr, sp.Matrix]]:
    """(mass, position in base_link) of the five point masses and the hull's centre."""
    b, length = hip_offset, leg_length
    return [
        (body_mass, sp.Matrix([0, 0, 0])),
        (body_mass, sp.Matrix([0, b, 0])),
        (body_mass, sp.Matrix([0, -b, 0])),
        (leg_mass, sp.Matrix([length * sp.cos(phi1), b, length * sp.sin(phi1)])),
        (leg_mass, sp.Matrix([length * sp.cos(phi2), -b, length * sp.sin(phi2)])),
        (hull_mass, sp.Matrix([0, 0, -hull_com_depth])),
    ]


def hull_inertia() -> sp.Matrix:
    """The hull's inertia about its centre of mass, base_link axes, kg m^2."""
    return sp.diag(hull_ixx, hull_iyy, hull_izz)


def total_mass() -> sp.Expr:
    return sum((m for m, _ in point_masses()), sp.Integer(0))


def mass_moment() -> sp.Matrix:
    """c = sum m r over all masses, base_link, kg m (the static pitch is atan2(c_x, -c_z))."""
    return sum((m * r for m, r in point_masses()), sp.zeros(3, 1))


def _rate(expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
    """Time derivative through the shape coordinates at fixed speeds (the u_dot-free part)."""
    return sum((sp.diff(expr, c) * c_rate for c, c_rate in _SHAPE), sp.zeros(*expr.shape)
               if isinstance(expr, sp.MatrixBase) else sp.Integer(0))


def kinematic_map() -> sp.Matrix:
    """K(q), 7x5, with q_dot = K u: the rolling constraint gives x and y rates.

    x_dot = R omega_y, y_dot = -R omega_x (omega in world axes), the rest is the identity.
    """
    omega = world_angular_velocity()
    speeds = sp.Matrix(SPEEDS)
    rows = [sp.Matrix([hull_radius * omega[1]]).jacobian(speeds),
            sp.Matrix([-hull_radius * omega[0]]).jacobian(speeds)]
    return sp.Matrix.vstack(*rows, sp.eye(5))


@dataclass(frozen=True)
class Embedded:
    """M(q) u_dot = F(q, u, tau) and the quantities derived along the way.

    Attributes
    ----------
    mass_matrix:
        M, 5x5, symmetric; its leg block is m_l l^2 times the identity.
    forcing:
        F, 5x1: motor torques, damping, gravity and the velocity-product terms.
    kinematics:
        K, 7x5.
    contact_force_body:
        The floor's force on the robot in base_link, as a function of (q, u, u_dot) with the
        accelerations ``accelerations``: sum m (a + g g_b) (Newton for the whole robot).
    specific_force_body:
        What an accelerometer at B reads in base_link, a_B + g g_b, of (q, u, u_dot).
    leg_heights:
        Each leg mass's height above the floor, R + g_b . r, of q.
    kinetic_energy, potential_energy:
        T(q, u) and V(q) (zero at B's height and the floor), J.
    """

    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    kinematics: sp.Matrix
    contact_force_body: sp.Matrix
    specific_force_body: sp.Matrix
    leg_heights: sp.Matrix
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr


def embedded() -> Embedded:
    """Kane's equations in body components (see the module docstring)."""
    omega = body_angular_velocity()
    up = up_in_body()
    speeds = sp.Matrix(SPEEDS)
    u_dot = sp.Matrix(accelerations)
    n = len(SPEEDS)
    mass = sp.zeros(n, n)
    forcing = sp.zeros(n, 1)
    force = sp.zeros(3, 1)
    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    def acceleration_plus_gravity(r: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
        """(velocity, partial velocities, body components of a + g e_z less the u_dot part)
        of the body point or mass at ``r`` in base_link."""
        # Velocity: omega_b x (its position from the contact point) + its own rate.
        velocity = omega.cross(r + hull_radius * up) + _rate(r)
        rest = _rate(velocity) + omega.cross(velocity) + gravity * up
        return velocity, velocity.jacobian(speeds), rest

    for m, r in point_masses():
        velocity, partials, rest = acceleration_plus_gravity(r)
        mass += m * partials.T * partials
        forcing -= m * partials.T * rest
        force += m * (partials * u_dot + rest)
        kinetic += m * (velocity.T * velocity)[0, 0] / 2
        potential += m * gravity * (hull_radius + (up.T * r)[0, 0])
    inertia = hull_inertia()
    omega_partials = omega.jacobian(speeds)
    mass += omega_partials.T * inertia * omega_partials
    forcing -= omega_partials.T * (inertia * _rate(omega) + omega.cross(inertia * omega))
    kinetic += (omega.T * inertia * omega)[0, 0] / 2
    damping_torque = -sp.diag(*DAMPING) * omega
    forcing += omega_partials.T * damping_torque + sp.Matrix([0, 0, 0, tau1, tau2])
    _, partials, rest = acceleration_plus_gravity(sp.zeros(3, 1))
    heights = sp.Matrix([hull_radius + (up.T * r)[0, 0] for _, r in point_masses()[3:5]])
    return Embedded(mass_matrix=mass, forcing=forcing, kinematics=kinematic_map(),
                    contact_force_body=force, specific_force_body=partials * u_dot + rest,
                    leg_heights=heights, kinetic_energy=kinetic, potential_energy=potential)


@dataclass(frozen=True)
class MultiplierForm:
    """M8 q_ddot + h8 = Q8 + A^T lambda with A q_dot = 0, in q8 = (x, y, z, roll, ..., phi2).

    ``constraint_bias`` is A_dot q_dot, so the acceleration-level constraint reads
    A q_ddot = -constraint_bias. ``generalized_force`` Q8 holds gravity, damping and torques.
    """

    coordinates: tuple[sp.Symbol, ...]
    rates: tuple[sp.Symbol, ...]
    mass_matrix: sp.Matrix
    bias: sp.Matrix
    generalized_force: sp.Matrix
    constraint: sp.Matrix
    constraint_bias: sp.Matrix


def multiplier_form() -> MultiplierForm:
    """Lagrange with multipliers in world coordinates; an independent route to the same motion."""
    coords = (x, y, z, roll, pitch, yaw, phi1, phi2)
    rates = (x_rate, y_rate, z_rate, roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate)
    rot = rotation(roll, pitch, yaw)
    centre = sp.Matrix([x, y, z])
    qd = sp.Matrix(rates)
    q8 = sp.Matrix(coords)

    def time_derivative(expr: sp.Matrix) -> sp.Matrix:
        return expr.jacobian(q8) * qd

    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    for m, r in point_masses():
        position = centre + rot * r
        velocity = time_derivative(position)
        kinetic += m * (velocity.T * velocity)[0, 0] / 2
        potential += m * gravity * position[2]
    # The hull's rotational energy: omega_b from R^T R_dot, not from the Euler-rate formula.
    rot_rate = time_derivative(rot.reshape(9, 1)).reshape(3, 3)
    spin = rot.T * rot_rate
    omega_b = sp.Matrix([spin[2, 1], spin[0, 2], spin[1, 0]])
    kinetic += (omega_b.T * hull_inertia() * omega_b)[0, 0] / 2
    mass = sp.hessian(kinetic, rates)
    momentum = mass * qd
    bias = momentum.jacobian(q8) * qd - sp.Matrix([sp.diff(kinetic, c) for c in coords])
    # Damping torque on the body: its power is tau_b . omega_b, so Q = (d omega_b/d qd)^T tau_b.
    damping_torque = -sp.diag(*DAMPING) * omega_b
    force = (omega_b.jacobian(qd).T * damping_torque
             - sp.Matrix([sp.diff(potential, c) for c in coords])
             + sp.Matrix([0, 0, 0, 0, 0, 0, tau1, tau2]))
    # Velocity of the body point at the contact, B - R e_z: it must vanish (no slip, no lift).
    omega_world = rot * omega_b
    contact_velocity = qd[:3, 0] - omega_world.cross(sp.Matrix([0, 0, hull_radius]))
    constraint = contact_velocity.jacobian(qd)
    constraint_bias = (constraint * qd).jacobian(q8) * qd
    return MultiplierForm(coordinates=coords, rates=rates, mass_matrix=mass, bias=bias,
                          generalized_force=force, constraint=constraint,
                          constraint_bias=constraint_bias)


def naive_bias(equations: Embedded) -> sp.Matrix:
    """The WRONG velocity terms: Euler-Lagrange on T(q, u) after substituting the constraint.

    d/dt(dT/du) - dT/dq over the five independent coordinates, plus dV/dq. Kept for the test
    that shows the correct equations differ from it (it conserves energy all the same).
    """
    speeds = sp.Matrix(SPEEDS)
    coords = (roll, pitch, yaw, phi1, phi2)
    momentum = equations.mass_matrix * speeds
    rates = sp.Matrix(SPEEDS)
    total = equations.kinetic_energy - equations.potential_energy
    return (momentum.jacobian(sp.Matrix(coords)) * rates
            - sp.Matrix([sp.diff(total, c) for c in coords]))
