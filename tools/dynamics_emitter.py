"""What tools/generate_dynamics.py and tools/generate_rolling.py emit alike: straight-line
code after common-subexpression elimination, and the unrolled RK4 loop with the legs driven
through the motors' torque-speed band and joint friction (rrrobot_sim.actuator.LegDrive).

Every model comes out twice from the same text: pure Python (the readable reference, state
tuples in and out) and a numba variant (``@njit(cache=True)``, the state a float64 array
updated in place and the parameters a float64 array), so that one compiled closed loop
(rrrobot_sim.kernels) can call the three models' kernels with the same argument types.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import sympy as sp

SQUARE = re.compile(r"\b([A-Za-z_][A-Za-z_0-9]*)\*\*2\b")
NUMBA_DECORATOR = "@njit(cache=True)\n"


def code_lines(assignments: Sequence[tuple[str, sp.Expr]], indent: str) -> list[str]:
    """``name = expression`` lines as float code: no ``math.`` prefix, x**2 as x*x (float
    multiplication is several times cheaper than pow in CPython, and exact)."""
    return [SQUARE.sub(r"\1*\1", f"{indent}{name} = {sp.pycode(expression)}".replace("math.", ""))
            for name, expression in assignments]


def straight_line(outputs: Sequence[sp.Expr], names: Sequence[str], indent: str,
                  prefix: str = "x") -> list[str]:
    """Assignments computing ``outputs`` into ``names`` after common-subexpression elimination."""
    replacements, reduced = sp.cse(list(outputs), symbols=sp.numbered_symbols(prefix),
                                   optimizations="basic")
    return code_lines([(str(s), e) for s, e in replacements]
                      + list(zip(names, reduced, strict=True)), indent)


def parameter_lines(names: Sequence[str], indent: str, numba: bool) -> list[str]:
    """Unpack the ``parameters`` argument: a tuple in Python, an array (by index) in numba."""
    if numba:
        return [f"{indent}{name} = parameters[{k}]" for k, name in enumerate(names)]
    return [f"{indent}({', '.join(names)}) = parameters"]


@dataclass(frozen=True)
class Integrand:
    """How one model's RK4 stage is evaluated.

    ``coordinates`` q and ``speeds`` u make the state (q, u). ``derivative(stage, suffix)``
    is the line computing stage ``stage``'s rates from the state names with ``suffix``
    (leg torques t1, t2) into ``kinematic_rates(stage, suffix)`` (q_dot, one per coordinate)
    and ``a<stage>_<i>`` (u_dot); ``leg_rates`` name the two leg speeds.
    """

    coordinates: tuple[str, ...]
    speeds: tuple[str, ...]
    derivative: Callable[[int, str], str]
    kinematic_rates: Callable[[int, str], list[str]]
    leg_rates: tuple[str, str]


def drive_lines(leg: int, rate: str, indent: str) -> list[str]:
    """rrrobot_sim.actuator.LegDrive, inline: the command within the torque-speed band at the
    step's starting leg speed (its sum kept as the delivered torque), less joint friction.
    The tests check it against LegDrive's readable methods."""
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


def rk4_body(model: Integrand, indent: str) -> list[str]:
    """The loop of ``count`` RK4 steps of ``h`` s over scalars (list arithmetic would cost as
    much as the model), with the leg commands (tau1, tau2) held and driven at every step."""
    q, u = model.coordinates, model.speeds
    inner = indent + "    "
    suffixes = {1: "", 2: "_2", 3: "_3", 4: "_4"}

    def advance(tag: str, factor: str, stage: int) -> list[str]:
        rates = model.kinematic_rates(stage, suffixes[stage])
        lines = [f"{inner}{n}_{tag} = {n} + {factor} * {r}" for n, r in zip(q, rates, strict=True)]
        lines += [f"{inner}{r}_{tag} = {r} + {factor} * a{stage}_{i}" for i, r in enumerate(u)]
        return lines

    lines = [
        f"{indent}half = 0.5 * h",
        f"{indent}sixth = h / 6.0",
        f"{indent}slope = torque_limit / max_speed",
        f"{indent}delivered1 = 0.0",
        f"{indent}delivered2 = 0.0",
        f"{indent}for _ in range(count):",
        *drive_lines(1, model.leg_rates[0], inner),
        *drive_lines(2, model.leg_rates[1], inner),
        inner + model.derivative(1, ""),
        *advance("2", "half", 1),
        inner + model.derivative(2, "_2"),
        *advance("3", "half", 2),
        inner + model.derivative(3, "_3"),
        *advance("4", "h", 3),
        inner + model.derivative(4, "_4"),
    ]
    for k, n in enumerate(q):
        r = [model.kinematic_rates(s, suffixes[s])[k] for s in (1, 2, 3, 4)]
        lines.append(f"{inner}{n} += sixth * ({r[0]} + 2.0 * ({r[1]} + {r[2]}) + {r[3]})")
    for i, n in enumerate(u):
        lines.append(f"{inner}{n} += sixth * (a1_{i} + 2.0 * (a2_{i} + a3_{i}) + a4_{i})")
    return lines


RK4_ARGUMENTS = "tau1, tau2, h, count, torque_limit, max_speed, damping, coulomb, smoothing"


def emit_rk4(name: str, model: Integrand, *, numba: bool, indent: str = "",
             state: str = "state", parameters: bool = True) -> str:
    """``name(state, tau1, tau2, h, count, drive..., parameters)``.

    Python: returns (state after the steps, delivered torque sums). numba: ``state`` is a
    float64 array overwritten with the result, and only the sums are returned.
    """
    names = ", ".join(model.coordinates + model.speeds)
    inside = indent + "    "
    signature = f"{state}, {RK4_ARGUMENTS}" + (", parameters" if parameters else "")
    head = [f"{indent}{NUMBA_DECORATOR if numba else ''}def {name}({signature}):",
            f'{inside}"""``count`` RK4 steps of ``h`` s with the leg commands (tau1, tau2) delivered by',
            f"{inside}the motors' torque-speed band and less joint friction, both re-evaluated at every",
            f"{inside}step; {f'overwrites ``{state}`` and returns' if numba else 'returns the state and'} "
            'the sums of the delivered motor torques."""']
    if numba:
        everything = model.coordinates + model.speeds
        unpack = [f"{inside}{n} = {state}[{k}]" for k, n in enumerate(everything)]
        store = [f"{inside}{state}[{k}] = {n}" for k, n in enumerate(everything)]
        tail = [*store, f"{inside}return delivered1, delivered2"]
    else:
        unpack = [f"{inside}{names} = {state}"]
        tail = [f"{inside}return ({names}), delivered1, delivered2"]
    return "\n".join([*head, *unpack, *rk4_body(model, inside), *tail])


def numba_header() -> list[str]:
    return ["from math import cos, sin, tanh", "", "from numba import njit"]


def generator_main(description: str, generate: Callable[[], Mapping[str, str]],
                   outputs: Mapping[str, pathlib.Path], script: str) -> int:
    """The generators' command line: print the Python module, ``--write`` every output,
    ``--check`` that the committed ones are what the generator makes now."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--check", action="store_true", help="fail if the committed files differ")
    parser.add_argument("--write", action="store_true", help="write the generated modules")
    args = parser.parse_args()
    code = generate()
    if args.check:
        stale = [str(path) for key, path in outputs.items()
                 if not path.exists() or path.read_text() != code[key]]
        for path in stale:
            print(f"{path} is stale: run {script} --write", file=sys.stderr)
        return 1 if stale else 0
    if args.write:
        for key, path in outputs.items():
            path.write_text(code[key])
    else:
        sys.stdout.write(code["python"])
    return 0
