#!/usr/bin/env python3
"""Derive the RRRobot yaw and roll-yaw equations of motion with SymPy and emit Python code.

The derivation follows docs/interface.md's geometry, not the paper's printed matrices (which carry
typos): point masses ``m_m`` at the body centre B and at (0, +-b, 0); leg masses ``m_l`` at
hip + l (cos phi, 0, sin phi) with the hips at (0, +-b, 0); attitude R = Rz(yaw) Rx(roll).
The body-frame angular velocity of R is (roll_rate, yaw_rate sin roll, yaw_rate cos roll).

From the kinetic energy T = 1/2 q_dot^T M(q) q_dot, Lagrange's equations give
M(q) q_ddot + h(q, q_dot) = Q with h = M_dot q_dot - dT/dq. The emitted module holds, per
model, ``mass_matrix`` (row-major tuple) and ``bias`` (the vector h), as straight-line float
code after common-subexpression elimination, because the integrator calls them hundreds of
thousands of times per run and NumPy's per-call overhead would dominate.

Usage: ``python tools/generate_dynamics.py > src/rrrobot_sim/rrrobot_sim/_generated_dynamics.py``
(``--check`` compares instead of printing; the test suite runs the same comparison).
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys

import sympy as sp

OUTPUT = (
    pathlib.Path(__file__).resolve().parents[1]
    / "src/rrrobot_sim/rrrobot_sim/_generated_dynamics.py"
)

m_m, m_l, l, b = sp.symbols("body_mass leg_mass leg_length hip_offset", positive=True)  # noqa: E741


def kinetic_energy(q: list[sp.Symbol], qd: list[sp.Symbol], with_roll: bool) -> sp.Expr:
    """Kinetic energy of the point-mass model, expressed in the body frame."""
    if with_roll:
        roll, _yaw, phi1, phi2 = q
        roll_rate, yaw_rate, phi1_rate, phi2_rate = qd
    else:
        roll, roll_rate = sp.Integer(0), sp.Integer(0)
        _yaw, phi1, phi2 = q
        yaw_rate, phi1_rate, phi2_rate = qd
    omega = sp.Matrix([roll_rate, yaw_rate * sp.sin(roll), yaw_rate * sp.cos(roll)])

    def point(mass: sp.Expr, position: sp.Matrix, rate: sp.Matrix) -> sp.Expr:
        velocity = omega.cross(position) + rate
        return sp.Rational(1, 2) * mass * (velocity.T * velocity)[0, 0]

    zero = sp.zeros(3, 1)
    energy = point(m_m, sp.Matrix([0, b, 0]), zero) + point(m_m, sp.Matrix([0, -b, 0]), zero)
    for phi, phi_rate, side in ((phi1, phi1_rate, 1), (phi2, phi2_rate, -1)):
        leg = sp.Matrix([l * sp.cos(phi), side * b, l * sp.sin(phi)])
        leg_rate = sp.Matrix([-l * sp.sin(phi), 0, l * sp.cos(phi)]) * phi_rate
        energy += point(m_l, leg, leg_rate)
    return sp.expand(energy)


def equations(with_roll: bool) -> tuple[list[sp.Symbol], list[sp.Symbol], sp.Matrix, sp.Matrix]:
    """Return (q, q_dot, M, h) for one model."""
    names = ["roll", "yaw", "phi1", "phi2"] if with_roll else ["yaw", "phi1", "phi2"]
    q = list(sp.symbols(names))
    qd = list(sp.symbols([f"{n}_rate" for n in names]))
    energy = kinetic_energy(q, qd, with_roll)
    mass = sp.hessian(energy, qd).applyfunc(sp.trigsimp)
    momentum = mass * sp.Matrix(qd)
    mass_rate_times_qd = sp.Matrix(
        [sum(sp.diff(momentum[i], qj) * qdj for qj, qdj in zip(q, qd, strict=True))
         for i in range(len(q))]
    )
    grad_energy = sp.Matrix([sp.diff(energy, qi) for qi in q])
    bias = (mass_rate_times_qd - grad_energy).applyfunc(sp.expand)
    return q, qd, mass, bias


SOLVE = {
    # Schur complement on the body block; the leg block of M is leg_inertia * I (checked by
    # rrrobot_sim.models.Model and by the tests). f = Q - h is the net generalized force.
    "yaw": """\
    f0 = -yaw_damping * yaw_rate - h0
    f1 = tau1 - h1
    f2 = tau2 - h2
    a0 = (f0 - (m1 * f1 + m2 * f2) * inv_d) / (m0 - (m1 * m1 + m2 * m2) * inv_d)
    return (a0, (f1 - m1 * a0) * inv_d, (f2 - m2 * a0) * inv_d)""",
    "roll_yaw": """\
    f0 = -roll_damping * roll_rate - h0
    f1 = -yaw_damping * yaw_rate - h1
    f2 = tau1 - h2
    f3 = tau2 - h3
    s00 = m0 - (m2 * m2 + m3 * m3) * inv_d
    s01 = m1 - (m2 * m6 + m3 * m7) * inv_d
    s11 = m5 - (m6 * m6 + m7 * m7) * inv_d
    r0 = f0 - (m2 * f2 + m3 * f3) * inv_d
    r1 = f1 - (m6 * f2 + m7 * f3) * inv_d
    det = s00 * s11 - s01 * s01
    a0 = (s11 * r0 - s01 * r1) / det
    a1 = (s00 * r1 - s01 * r0) / det
    return (a0, a1, (f2 - m2 * a0 - m6 * a1) * inv_d, (f3 - m3 * a0 - m7 * a1) * inv_d)""",
}

PARAMETERS = "body_mass, leg_mass, leg_length, hip_offset"
SQUARE = re.compile(r"\b([A-Za-z_][A-Za-z_0-9]*)\*\*2\b")


def straight_line(outputs: list[sp.Expr], names: list[str], indent: str, prefix: str = "x") -> list[str]:
    """Assignments computing ``outputs`` into ``names`` after common-subexpression elimination."""
    replacements, reduced = sp.cse(outputs, symbols=sp.numbered_symbols(prefix), optimizations="basic")
    lines = [f"{indent}{symbol} = {sp.pycode(expression)}" for symbol, expression in replacements]
    lines += [f"{indent}{name} = {sp.pycode(out)}" for name, out in zip(names, reduced, strict=True)]
    # x**2 -> x*x: float multiplication is several times cheaper than pow in CPython.
    return [SQUARE.sub(r"\1*\1", line.replace("math.", "")) for line in lines]


def hoist_parameters(
    outputs: list[sp.Expr], q: list[sp.Symbol], qd: list[sp.Symbol]
) -> tuple[list[sp.Expr], list[tuple[sp.Symbol, sp.Expr]], list[tuple[sp.Symbol, sp.Expr]]]:
    """Rewrite outputs as polynomials in sin/cos of the angles and the rates.

    Each distinct parameter-only coefficient becomes a constant ``k<i>``, computed once when
    the acceleration function is built instead of on every call.
    """
    angles = [a for a in q if str(a) != "yaw"]
    trig = {}
    for angle in angles:
        trig[sp.sin(angle)] = sp.Symbol(f"s_{angle}")
        trig[sp.cos(angle)] = sp.Symbol(f"c_{angle}")
    gens = [*trig.values(), *qd]
    constants: dict[sp.Expr, sp.Symbol] = {}
    rewritten = []
    for expr in outputs:
        poly = sp.Poly(sp.expand(sp.expand_trig(expr).subs(trig)), *gens)
        total = sp.Integer(0)
        for monomial, coeff in poly.terms():
            coeff = sp.factor(coeff)
            sign = 1
            if coeff.could_extract_minus_sign():
                coeff, sign = -coeff, -1
            # Numbers stay inline; parameter expressions become hoisted constants.
            key = (coeff if coeff.is_number
                   else constants.setdefault(coeff, sp.Symbol(f"k{len(constants)}")))
            total += sign * key * sp.prod(g**e for g, e in zip(gens, monomial, strict=True))
        rewritten.append(total)
    trig_definitions = [(symbol, function) for function, symbol in trig.items()]
    hoisted = [(symbol, coeff) for coeff, symbol in constants.items()]
    return rewritten, hoisted, trig_definitions


def bias_from_partials(
    mass: sp.Matrix, q: list[sp.Symbol], qd: list[sp.Symbol]
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """h through the partials of M, for the hot path: fewer operations than expanded h.

    h_i = sum_jk dM_ij/dq_k qd_k qd_j - 1/2 sum_jl dM_jl/dq_i qd_j qd_l, with each nonzero
    partial dM_ij/dq_k (i <= j) a named intermediate ``d<i><j>_<k>``.
    """
    n = len(q)
    partials: dict[tuple[int, int, int], sp.Symbol] = {}
    definitions = []
    for i in range(n):
        for j in range(i, n):
            for k, qk in enumerate(q):
                derivative = sp.diff(mass[i, j], qk)
                if derivative != 0:
                    symbol = sp.Symbol(f"d{i}{j}_{k}")
                    partials[(i, j, k)] = symbol
                    definitions.append((symbol, derivative))

    def d(i: int, j: int, k: int) -> sp.Expr:
        return partials.get((min(i, j), max(i, j), k), sp.Integer(0))

    bias = []
    for i in range(n):
        h = sum(d(i, j, k) * qd[k] * qd[j] for j in range(n) for k in range(n))
        h -= sp.Rational(1, 2) * sum(d(j, m, i) * qd[j] * qd[m] for j in range(n) for m in range(n))
        bias.append(sp.expand(h))
    return definitions, bias


def emit_model(model: str, with_roll: bool) -> str:
    q, qd, mass, bias = equations(with_roll)
    n = len(q)
    mass_entries = [mass[i, j] for i in range(n) for j in range(n)]
    m_names = [f"m{k}" for k in range(n * n)]
    h_names = [f"h{k}" for k in range(n)]
    state = ", ".join(str(s) for s in q + qd)
    damping = "roll_damping, yaw_damping" if with_roll else "yaw_damping"
    needed = [0, 1, 2, 3, 5, 6, 7] if with_roll else [0, 1, 2]
    partials, fast_bias = bias_from_partials(mass, q, qd)
    fast_outputs, constants, trig = hoist_parameters(
        [mass_entries[k] for k in needed] + [e for _, e in partials], q, qd)
    fast_names = [m_names[k] for k in needed] + [str(sym) for sym, _ in partials]
    out = [
        f"def {model}_mass_matrix({', '.join(map(str, q))}, {PARAMETERS}):",
        f'    """Mass matrix M(q) of the {model} model, row-major {n}x{n}, kg m^2."""',
        *straight_line(mass_entries, m_names, "    "),
        f"    return ({', '.join(m_names)})",
        "",
        "",
        f"def {model}_bias({state}, {PARAMETERS}):",
        f'    """h(q, q_dot) = C(q, q_dot) q_dot of the {model} model, N m."""',
        *straight_line(list(bias), h_names, "    "),
        f"    return ({', '.join(h_names)})",
        "",
        "",
        f"def {model}_acceleration_function({PARAMETERS}, {damping}):",
        f'    """q_ddot(q, q_dot, tau1, tau2) of the {model} model for fixed parameters."""',
        "    inv_d = 1.0 / (leg_mass * leg_length**2)",
        *(f"    {s} = {sp.pycode(e)}" for s, e in constants),
        "    # Closure variables are faster to look up than module globals in the hot path.",
        "    local_sin, local_cos = sin, cos",
        "",
        f"    def acceleration({state}, tau1, tau2):",
        *(f"        {s} = {sp.pycode(e).replace('math.', 'local_')}" for s, e in trig),
        *straight_line(fast_outputs, fast_names, "        "),
        *straight_line(fast_bias, h_names, "        ", prefix="y"),
        *("    " + line for line in SOLVE[model].splitlines()),
        "",
        "    return acceleration",
    ]
    return "\n".join(out)


def emit_rk4(model: str, names: list[str]) -> str:
    """Unrolled fixed-step RK4 over scalars: list arithmetic would cost as much as the model."""
    rates = [f"{n}_rate" for n in names]
    indent = " " * 12

    def call(stage: int, suffix: str) -> str:
        args = ", ".join([n + suffix for n in names] + [r + suffix for r in rates])
        results = ", ".join(f"a{stage}_{i}" for i in range(len(names)))
        return f"{indent}{results} = acceleration({args}, t1, t2)"

    def drive(leg: int, rate: str) -> list[str]:
        # rrrobot_sim.actuator.LegDrive, inline: the torque-speed band held over the step,
        # then joint friction. The tests check it against LegDrive's readable methods.
        t = f"t{leg}"
        return [
            f"{indent}upper = torque_limit - slope * {rate}",
            f"{indent}if upper > torque_limit:",
            f"{indent}    upper = torque_limit",
            f"{indent}lower = -torque_limit - slope * {rate}",
            f"{indent}if lower < -torque_limit:",
            f"{indent}    lower = -torque_limit",
            f"{indent}{t} = tau{leg} if tau{leg} > lower else lower",
            f"{indent}if {t} > upper:",
            f"{indent}    {t} = upper",
            f"{indent}delivered{leg} += {t}",
            f"{indent}if coulomb:",
            f"{indent}    {t} -= damping * {rate} + coulomb * tanh({rate} / smoothing)",
            f"{indent}elif damping:",
            f"{indent}    {t} -= damping * {rate}",
        ]

    def stage(tag: str, factor: str, rate_suffix: str, accel: int) -> list[str]:
        lines = [f"{indent}{n}_{tag} = {n} + {factor} * {r}{rate_suffix}"
                 for n, r in zip(names, rates, strict=True)]
        lines += [f"{indent}{r}_{tag} = {r} + {factor} * a{accel}_{i}" for i, r in enumerate(rates)]
        return lines

    out = [
        f"def {model}_rk4_function(acceleration):",
        f'    """steps(x, tau1, tau2, h, count, drive...): ``count`` RK4 steps of the {model} model',
        "    with the leg commands (tau1, tau2) delivered by the motors' torque-speed band and less",
        "    joint friction, both re-evaluated at every step; returns the state and the sums of",
        '    the delivered motor torques."""',
        "",
        "    def steps(x, tau1, tau2, h, count, torque_limit, max_speed, damping, coulomb, smoothing):",
        f"        {', '.join(names + rates)} = x",
        "        half = 0.5 * h",
        "        sixth = h / 6.0",
        "        slope = torque_limit / max_speed",
        "        delivered1 = 0.0",
        "        delivered2 = 0.0",
        "        for _ in range(count):",
        *drive(1, rates[-2]),
        *drive(2, rates[-1]),
        call(1, ""),
        *stage("2", "half", "", 1),
        call(2, "_2"),
        *stage("3", "half", "_2", 2),
        call(3, "_3"),
        *stage("4", "h", "_3", 3),
        call(4, "_4"),
        *(f"{indent}{n} += sixth * ({r} + 2.0 * ({r}_2 + {r}_3) + {r}_4)"
          for n, r in zip(names, rates, strict=True)),
        *(f"{indent}{r} += sixth * (a1_{i} + 2.0 * (a2_{i} + a3_{i}) + a4_{i})"
          for i, r in enumerate(rates)),
        f"        return ({', '.join(names + rates)}), delivered1, delivered2",
        "",
        "    return steps",
    ]
    return "\n".join(out)


def generate() -> str:
    header = [
        "# Generated by tools/generate_dynamics.py from the point-mass kinetic energy. Do not edit:",
        "# change the generator and regenerate; src/rrrobot_sim/test/test_generated_dynamics.py",
        "# checks they agree.",
        "# ruff: noqa",
        "# mypy: ignore-errors",
        "from math import cos, sin, tanh",
    ]
    blocks = []
    for model, with_roll in (("yaw", False), ("roll_yaw", True)):
        blocks.append(emit_model(model, with_roll))
        names = ["roll", "yaw", "phi1", "phi2"] if with_roll else ["yaw", "phi1", "phi2"]
        blocks.append(emit_rk4(model, names))
    return "\n".join(header) + "\n\n\n" + "\n\n\n".join(blocks) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if the committed file differs")
    parser.add_argument("--write", action="store_true", help=f"write {OUTPUT}")
    args = parser.parse_args()
    code = generate()
    if args.check:
        if OUTPUT.read_text() != code:
            print(f"{OUTPUT} is stale: run tools/generate_dynamics.py --write", file=sys.stderr)
            return 1
        return 0
    if args.write:
        OUTPUT.write_text(code)
    else:
        sys.stdout.write(code)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
