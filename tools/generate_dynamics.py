#!/usr/bin/env python3
"""Emit the RRRobot yaw and roll-yaw equations of motion derived with SymPy.

The derivation itself (kinetic energy of the point masses, Lagrange's equations
M(q) q_ddot + h(q, q_dot) = Q) lives in ``rrrobot_sim.derive.fixed_base``, shared with the
controllability analysis. Two modules come out of it through the emitter shared with
tools/generate_rolling.py (tools/dynamics_emitter.py):

- ``_generated_dynamics.py``: per model ``mass_matrix`` (row-major tuple) and ``bias`` (the
  vector h), the acceleration with hoisted parameter constants and the unrolled RK4 with the
  legs driven, as straight-line float code after common-subexpression elimination: the
  readable reference;
- ``_generated_dynamics_numba.py``: the same acceleration and RK4 under ``njit(cache=True)``,
  the constants in a ``parameters`` array and the state an array updated in place: what the
  simulator and the compiled closed loop step with.

Usage: ``python tools/generate_dynamics.py --write`` (``--check`` compares; the test suite
runs the same comparison).
"""

from __future__ import annotations

import pathlib
import sys

import sympy as sp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from dynamics_emitter import (
    NUMBA_DECORATOR,
    Integrand,
    generator_main,
    numba_header,
    parameter_lines,
    straight_line,
)
from dynamics_emitter import emit_rk4 as emit_rk4_loop

from rrrobot_sim.derive.fixed_base import equations

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "src/rrrobot_sim/rrrobot_sim"
OUTPUTS = {"python": PACKAGE / "_generated_dynamics.py", "numba": PACKAGE / "_generated_dynamics_numba.py"}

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


def acceleration_parts(model: str, with_roll: bool) -> dict[str, object]:
    """The pieces of one model's acceleration: hoisted constants, trig, straight-line body."""
    q, qd, mass, _ = equations(with_roll)
    n = len(q)
    mass_entries = [mass[i, j] for i in range(n) for j in range(n)]
    needed = [0, 1, 2, 3, 5, 6, 7] if with_roll else [0, 1, 2]
    partials, fast_bias = bias_from_partials(mass, q, qd)
    fast_outputs, constants, trig = hoist_parameters(
        [mass_entries[k] for k in needed] + [e for _, e in partials], q, qd)
    fast_names = [f"m{k}" for k in needed] + [str(sym) for sym, _ in partials]
    return {"q": q, "qd": qd, "constants": constants, "trig": trig, "outputs": fast_outputs,
            "names": fast_names, "bias": fast_bias}


def constant_lines(constants: list[tuple[sp.Symbol, sp.Expr]]) -> list[str]:
    """The hoisted parameter constants, computed once per model (pow is fine off the hot path)."""
    return [f"    {s} = {sp.pycode(e)}" for s, e in constants]


def acceleration_body(model: str, parts: dict[str, object], indent: str, trig_prefix: str) -> list[str]:
    trig = parts["trig"]
    assert isinstance(trig, list)
    n = len(parts["q"])  # type: ignore[arg-type]
    return [
        *(f"{indent}{s} = {sp.pycode(e).replace('math.', trig_prefix)}" for s, e in trig),
        *straight_line(parts["outputs"], parts["names"], indent),  # type: ignore[arg-type]
        *straight_line(parts["bias"], [f"h{k}" for k in range(n)], indent, prefix="y"),  # type: ignore[arg-type]
        *(indent[4:] + line for line in SOLVE[model].splitlines()),
    ]


def emit_model(model: str, with_roll: bool) -> str:
    q, qd, mass, bias = equations(with_roll)
    n = len(q)
    mass_entries = [mass[i, j] for i in range(n) for j in range(n)]
    m_names = [f"m{k}" for k in range(n * n)]
    h_names = [f"h{k}" for k in range(n)]
    state = ", ".join(str(s) for s in q + qd)
    damping = "roll_damping, yaw_damping" if with_roll else "yaw_damping"
    parts = acceleration_parts(model, with_roll)
    constants = parts["constants"]
    assert isinstance(constants, list)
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
        *constant_lines(constants),
        "    # Closure variables are faster to look up than module globals in the hot path.",
        "    local_sin, local_cos = sin, cos",
        "",
        f"    def acceleration({state}, tau1, tau2):",
        *acceleration_body(model, parts, "        ", "local_"),
        "",
        "    return acceleration",
    ]
    return "\n".join(out)


def integrand(names: list[str], call: str) -> Integrand:
    """RK4 stages of a pinned model: q_dot is the rates, u_dot the model's acceleration."""
    rates = [f"{n}_rate" for n in names]

    def derivative(stage: int, suffix: str) -> str:
        args = ", ".join([n + suffix for n in names] + [r + suffix for r in rates])
        results = ", ".join(f"a{stage}_{i}" for i in range(len(names)))
        return f"{results} = {call.format(args=args)}"

    return Integrand(tuple(names), tuple(rates), derivative,
                     lambda stage, suffix: [r + suffix for r in rates], (rates[-2], rates[-1]))


def emit_rk4(model: str, names: list[str]) -> str:
    """The Python reference's steps, closing over the model's acceleration function."""
    steps = emit_rk4_loop("steps", integrand(names, "acceleration({args}, t1, t2)"), numba=False,
                          indent="    ", state="x", parameters=False)
    return "\n".join([
        f"def {model}_rk4_function(acceleration):",
        f'    """steps(x, tau1, tau2, h, count, drive...) of the {model} model (see the body)."""',
        "",
        steps,
        "",
        "    return steps",
    ])


def emit_numba(model: str, with_roll: bool, names: list[str]) -> str:
    """The compiled twin: the hoisted constants in a ``parameters`` array (computed by the
    same expressions, so the same bits), the acceleration and the in-place RK4 kernel."""
    parts = acceleration_parts(model, with_roll)
    constants = parts["constants"]
    assert isinstance(constants, list)
    damping = ["roll_damping", "yaw_damping"] if with_roll else ["yaw_damping"]
    kernel_names = ["inv_d", *(str(s) for s, _ in constants), *damping]
    state = ", ".join(str(s) for s in parts["q"] + parts["qd"])  # type: ignore[operator]
    return "\n".join([
        f"def {model}_parameters({PARAMETERS}, {', '.join(damping)}):",
        f'    """The ``parameters`` array of the {model} kernels (plain Python, called once)."""',
        "    inv_d = 1.0 / (leg_mass * leg_length**2)",
        *constant_lines(constants),
        f"    return np.array(({', '.join(kernel_names)}), dtype=np.float64)",
        "",
        "",
        f"{NUMBA_DECORATOR}def {model}_acceleration({state}, tau1, tau2, parameters):",
        f'    """q_ddot of the {model} model for the ``parameters`` of {model}_parameters."""',
        *parameter_lines(kernel_names, "    ", numba=True),
        *acceleration_body(model, parts, "    ", ""),
        "",
        "",
        emit_rk4_loop(f"{model}_rk4_steps",
                      integrand(names, f"{model}_acceleration({{args}}, t1, t2, parameters)"), numba=True),
    ])


MODELS = (("yaw", False, ["yaw", "phi1", "phi2"]), ("roll_yaw", True, ["roll", "yaw", "phi1", "phi2"]))


def generate() -> dict[str, str]:
    header = [
        "# Generated by tools/generate_dynamics.py from the point-mass kinetic energy. Do not edit:",
        "# change the generator and regenerate; src/rrrobot_sim/test/test_generated_dynamics.py",
        "# checks they agree.",
        "# ruff: noqa",
        "# mypy: ignore-errors",
    ]
    python = [emit_model(m, r) + "\n\n\n" + emit_rk4(m, names) for m, r, names in MODELS]
    numba = [emit_numba(m, r, names) for m, r, names in MODELS]
    return {
        "python": "\n".join([*header, "from math import cos, sin, tanh"]) + "\n\n\n"
                  + "\n\n\n".join(python) + "\n",
        "numba": "\n".join([*header, "# _generated_dynamics.py's equations, compiled: the hot path.",
                            "import numpy as np", *numba_header()]) + "\n\n\n"
                 + "\n\n\n".join(numba) + "\n",
    }


def main() -> int:
    return generator_main(__doc__.splitlines()[0], generate, OUTPUTS, "tools/generate_dynamics.py")


if __name__ == "__main__":
    raise SystemExit(main())
