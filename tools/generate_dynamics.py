#!/usr/bin/env python3
"""Emit Python code for the RRRobot yaw and roll-yaw equations of motion derived with SymPy.

The derivation itself (kinetic energy of the point masses, Lagrange's equations
M(q) q_ddot + h(q, q_dot) = Q) lives in ``rrrobot_sim.derive.fixed_base``, shared with the
controllability analysis. The emitted module holds, per model,
``mass_matrix`` (row-major tuple) and ``bias`` (the vector h), as straight-line float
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

from rrrobot_sim.derive.fixed_base import equations

OUTPUT = (
    pathlib.Path(__file__).resolve().parents[1]
    / "src/rrrobot_sim/rrrobot_sim/_generated_dynamics.py"
)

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
