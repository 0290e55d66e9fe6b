#!/usr/bin/env python3
"""Emit the rolling model's straight-line code from its SymPy derivation.

The equations come from ``rrrobot_sim.derive.rolling.embedded`` (Kane's equations with the
rolling constraint embedded in the speeds): M(q) u_dot = F(q, u, tau) and q_dot = K(q) u.
The leg block of M is m_l l^2 times the identity, so the emitted solve is a Schur complement
onto the 3x3 body block, inverted by cofactors: plain float arithmetic, no NumPy per call.

Two modules come out of the same text:

- ``_generated_rolling.py``: pure Python, the readable reference (and what the tests check
  against the derivation);
- ``_generated_rolling_numba.py``: the same functions under ``numba.njit(cache=True)``, the
  simulator's hot path (CPython float arithmetic is about 60x slower on this model).

Usage: ``python tools/generate_rolling.py --write`` (``--check`` compares; the test suite
runs the same comparison).
"""

from __future__ import annotations

import pathlib
import sys

import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src/rrrobot_sim"))
sys.path.insert(0, str(ROOT / "tools"))

from dynamics_emitter import (  # noqa: E402
    NUMBA_DECORATOR,
    Integrand,
    emit_rk4,
    generator_main,
    numba_header,
    parameter_lines,
)
from dynamics_emitter import straight_line as cse_lines  # noqa: E402

from rrrobot_sim.derive import rolling as d  # noqa: E402

PACKAGE = ROOT / "src/rrrobot_sim/rrrobot_sim"
OUTPUTS = {"python": PACKAGE / "_generated_rolling.py", "numba": PACKAGE / "_generated_rolling_numba.py"}
PARAMETER_NAMES = [str(s) for s in (*d.PARAMETERS, *d.DAMPING)]
Q = "x, y, roll, pitch, yaw, phi1, phi2"
U = "roll_rate, pitch_rate, yaw_rate, phi1_rate, phi2_rate"


def trig_symbols(expressions: list[sp.Expr]) -> tuple[list[sp.Expr], list[str]]:
    """sin/cos of each angle as a named local computed once, in front of the CSE'd code."""
    replacements = {}
    lines = []
    for angle in (d.roll, d.pitch, d.yaw, d.phi1, d.phi2):
        for function, prefix in ((sp.sin, "s"), (sp.cos, "c")):
            symbol = sp.Symbol(f"{prefix}_{angle}")
            replacements[function(angle)] = symbol
            lines.append(f"{symbol} = {function.__name__}({angle})")
    rewritten = [e.xreplace(replacements) for e in expressions]
    used = set().union(*(e.free_symbols for e in rewritten))
    return rewritten, [line for line in lines if sp.Symbol(line.split(" = ")[0]) in used]


def straight_line(outputs: list[sp.Expr], names: list[str], indent: str) -> list[str]:
    """Assignments computing ``outputs`` into ``names``: the angles' sin/cos first, then CSE."""
    outputs, trig = trig_symbols(outputs)
    return [f"{indent}{line}" for line in trig] + cse_lines(outputs, names, indent, prefix="t")


SOLVE = """\
    # Schur complement onto the body block: the leg block of M is m_l l^2 times the identity.
    inv_d = 1.0 / (leg_mass * leg_length * leg_length)
    s00 = m00 - (m03 * m03 + m04 * m04) * inv_d
    s01 = m01 - (m03 * m13 + m04 * m14) * inv_d
    s02 = m02 - (m03 * m23 + m04 * m24) * inv_d
    s11 = m11 - (m13 * m13 + m14 * m14) * inv_d
    s12 = m12 - (m13 * m23 + m14 * m24) * inv_d
    s22 = m22 - (m23 * m23 + m24 * m24) * inv_d
    r0 = f0 - (m03 * f3 + m04 * f4) * inv_d
    r1 = f1 - (m13 * f3 + m14 * f4) * inv_d
    r2 = f2 - (m23 * f3 + m24 * f4) * inv_d
    c00 = s11 * s22 - s12 * s12
    c01 = s02 * s12 - s01 * s22
    c02 = s01 * s12 - s02 * s11
    c11 = s00 * s22 - s02 * s02
    c12 = s01 * s02 - s00 * s12
    c22 = s00 * s11 - s01 * s01
    inv_det = 1.0 / (s00 * c00 + s01 * c01 + s02 * c02)
    a0 = (c00 * r0 + c01 * r1 + c02 * r2) * inv_det
    a1 = (c01 * r0 + c11 * r1 + c12 * r2) * inv_det
    a2 = (c02 * r0 + c12 * r1 + c22 * r2) * inv_det
    a3 = (f3 - m03 * a0 - m13 * a1 - m23 * a2) * inv_d
    a4 = (f4 - m04 * a0 - m14 * a1 - m24 * a2) * inv_d"""

MASS_ENTRIES = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 1), (1, 2), (1, 3), (1, 4),
                (2, 2), (2, 3), (2, 4)]
"""The entries SOLVE reads: the upper body block and the body-leg coupling (M is symmetric)."""


def emit(eq: d.Embedded, numba: bool) -> str:
    decorator = NUMBA_DECORATOR if numba else ""
    unpack = parameter_lines(PARAMETER_NAMES, "    ", numba)
    kinematics = eq.kinematics
    speeds = sp.Matrix(d.SPEEDS)
    x_rate, y_rate = (kinematics[i, :] * speeds for i in (0, 1))
    mass = [eq.mass_matrix[i, j] for i, j in MASS_ENTRIES]
    mass_names = [f"m{i}{j}" for i, j in MASS_ENTRIES]
    state = f"{Q}, {U}"
    accel = ", ".join(str(a) for a in d.accelerations)
    full_mass = [eq.mass_matrix[i, j] for i in range(5) for j in range(5)]
    blocks = [
        f"{decorator}def rolling_mass_matrix({Q}, parameters):",
        '    """M(q), row-major 5x5, in the speeds (roll, pitch, yaw, phi1, phi2) rates."""',
        *unpack,
        *straight_line(full_mass, [f"m{k}" for k in range(25)], "    "),
        f"    return ({', '.join(f'm{k}' for k in range(25))})",
        "",
        "",
        f"{decorator}def rolling_forcing({state}, tau1, tau2, parameters):",
        '    """F(q, u, tau): torques, damping, gravity, velocity-product terms; N m."""',
        *unpack,
        *straight_line(list(eq.forcing), [f"f{k}" for k in range(5)], "    "),
        "    return (f0, f1, f2, f3, f4)",
        "",
        "",
        f"{decorator}def rolling_derivative({state}, tau1, tau2, parameters):",
        '    """(x_dot, y_dot, u_dot): the rolling constraint and M^-1 F; m/s and rad/s^2."""',
        *unpack,
        *straight_line([x_rate[0], y_rate[0], *mass, *eq.forcing],
                       ["x_rate", "y_rate", *mass_names, *(f"f{k}" for k in range(5))], "    "),
        SOLVE,
        "    return (x_rate, y_rate, a0, a1, a2, a3, a4)",
        "",
        "",
        f"{decorator}def rolling_observation({state}, tau1, tau2, parameters):",
        '    """What the simulator reports at a state under the torques: x_dot, y_dot, u_dot; the',
        "    floor's force on the robot in base_link (N, Newton for the whole robot); the",
        '    accelerometer at B in base_link (m/s^2); each leg mass\'s height above the floor (m)."""',
        f"    x_rate, y_rate, {accel} = rolling_derivative({state}, tau1, tau2, parameters)",
        *unpack,
        *straight_line([*eq.contact_force_body, *eq.specific_force_body, *eq.leg_heights],
                       ["fx", "fy", "fz", "ax", "ay", "az", "h1", "h2"], "    "),
        f"    return (x_rate, y_rate, {accel}, fx, fy, fz, ax, ay, az, h1, h2)",
        "",
        "",
        f"{decorator}def rolling_energy({state}, parameters):",
        '    """(kinetic, potential) energy, J; potential is zero with every mass at the floor."""',
        *unpack,
        *straight_line([eq.kinetic_energy, eq.potential_energy], ["kinetic", "potential"], "    "),
        "    return (kinetic, potential)",
        "",
        "",
        emit_rk4("rolling_rk4_steps", INTEGRAND, numba=numba),
    ]
    return "\n".join(blocks)


def _derivative(stage: int, suffix: str) -> str:
    args = ", ".join(n + suffix for n in (*Q.split(", "), *U.split(", ")))
    return (f"xd{stage}, yd{stage}, {', '.join(f'a{stage}_{i}' for i in range(5))} = "
            f"rolling_derivative({args}, t1, t2, parameters)")


INTEGRAND = Integrand(
    coordinates=tuple(Q.split(", ")), speeds=tuple(U.split(", ")), derivative=_derivative,
    # q_dot = (x_dot, y_dot, u): the rolling constraint gives x_dot and y_dot.
    kinematic_rates=lambda stage, suffix: [f"xd{stage}", f"yd{stage}", *(n + suffix for n in U.split(", "))],
    leg_rates=("phi1_rate", "phi2_rate"))
"""RK4 stages of the rolling model; its legs are driven as in the other models."""


def generate() -> dict[str, str]:
    eq = d.embedded()
    header = [
        "# Generated by tools/generate_rolling.py from rrrobot_sim.derive.rolling. Do not edit:",
        "# change the derivation or the generator and regenerate; test_generated_rolling.py checks.",
        "# ruff: noqa",
        "# mypy: ignore-errors",
    ]
    python = [*header, "from math import cos, sin, tanh", "", "", emit(eq, numba=False)]
    numba = [*header, "# The same code as _generated_rolling.py, compiled: the simulator's hot path",
             "# (the state a float64 array updated in place, the parameters an array).",
             *numba_header(), "", "", emit(eq, numba=True)]
    return {"python": "\n".join(python) + "\n", "numba": "\n".join(numba) + "\n"}


def main() -> int:
    return generator_main(__doc__.splitlines()[0], generate, OUTPUTS, "tools/generate_rolling.py")


if __name__ == "__main__":
    raise SystemExit(main())
