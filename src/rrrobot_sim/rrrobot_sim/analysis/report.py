"""``rrrobot analyze``'s findings as text: ranks, singular values, the paper's claims.

Everything here is computed on the spot from the shared derivation; the paper's printed
expressions appear only as the other side of a comparison.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import sympy as sp

from rrrobot_sim.analysis import shape_space, yaw_claims
from rrrobot_sim.analysis.filtration import (
    RANK_TOLERANCE,
    Accessibility,
    NamedField,
    accessibility,
    field_matrix,
    filtration_levels,
    lie_bracket,
)
from rrrobot_sim.analysis.systems import ControlAffineSystem, control_affine
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import ParameterError
from rrrobot_sim.prescribed import integrate_prescribed_shape

GENERIC_STATES = {
    # A state with no symmetry: every leg angle and rate distinct and nonzero.
    "yaw": (0.1, 0.7, -0.4, 0.3, 0.9, -1.3),
    "roll_yaw": (0.05, 0.1, 0.7, -0.4, 0.2, 0.3, 0.9, -1.3),
    "rolling": (0.1, -0.2, 0.05, 0.3, 0.1, 0.7, -0.4, 0.2, -0.1, 0.3, 0.9, -1.3),
}
DEFAULT_DEPTH = 4


def parse_state(system: ControlAffineSystem, text: str | None) -> list[float]:
    """A state from ``--at``: ``rest``, NAME=VALUE,... (others zero) or all values in order."""
    if text is None:
        return list(GENERIC_STATES[system.name])
    if text.strip() == "rest":
        return system.rest_state()
    names = system.state_names
    try:
        if "=" in text:
            state = dict.fromkeys(names, 0.0)
            for item in text.split(","):
                key, _, value = item.partition("=")
                if key.strip() not in state:
                    raise ParameterError(f"unknown state coordinate {key.strip()!r}; "
                                         f"the {system.name} state is {', '.join(names)}")
                state[key.strip()] = float(value)
            values = [state[n] for n in names]
        else:
            values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise ParameterError(f"bad state {text!r}: {exc}") from exc
    if len(values) != len(names) or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"the {system.name} state needs {len(names)} finite values "
                             f"({', '.join(names)}), got {text!r}")
    return values


def _ranks(result: Accessibility) -> list[str]:
    lines = []
    for level in result.ranks:
        sigma = " ".join(f"{s:.2e}" for s in level.singular_values)
        zero = ""
        if level.zero_fields:
            zero = (f"  (zero here: {', '.join(level.zero_fields)})" if len(level.zero_fields) <= 3
                    else f"  ({len(level.zero_fields)} fields zero here)")
        lines.append(f"    G{level.level}: rank {level.rank}   singular values {sigma}{zero}")
    saturation = (f"reaches the bound {result.bound} at G{result.saturation}" if result.saturation
                  else f"below the bound {result.bound} up to G{result.ranks[-1].level}")
    lines.append(f"    {saturation}")
    return lines


def _body_reach(system: ControlAffineSystem, result: Accessibility) -> str:
    """From which level each body coordinate's own direction (every other state coordinate
    fixed: a net body motion) lies in the span. The legs are the last two coordinates."""
    reach = []
    for axis, name in enumerate(system.state_names[:system.position_count - 2]):
        level = result.first_level_spanning(axis)
        reach.append(f"{name} G{level}" if level else f"{name} not by G{result.ranks[-1].level}")
    return "    body directions (the others fixed) in the span from: " + ", ".join(reach)


def _unreachable(system: ControlAffineSystem, x: Sequence[float], result: Accessibility) -> list[str]:
    lines = []
    for row in result.unreachable:
        terms = ", ".join(f"{c:+.3f} {n}" for c, n in zip(row, system.state_names, strict=True)
                          if abs(c) > 5e-4)
        lines.append(f"    normal to G{result.ranks[-1].level}: ({terms})")
    for quantity in system.conserved:
        gradient = np.array([float(v) for v in quantity.gradient(list(x))])
        gradient /= np.linalg.norm(gradient)
        outside = gradient - result.unreachable.T @ (result.unreachable @ gradient)
        lines.append(f"    unit d({quantity.name}) has {float(np.linalg.norm(outside)):.1e} outside that "
                     "normal space")
    return lines


def kinematic_brackets(system: ControlAffineSystem) -> list[NamedField]:
    """X_i = [g_i, f] (G2) and their brackets [X1, X2] (G4), [X1, [X1, X2]] (G6),
    [X2, [X1, [X1, X2]]] (G8): at rest they act as the shape-space fields d/dphi_i and their
    brackets, a short path to the deep levels where the full filtration costs too much."""
    f = system.drift
    first, second = (lie_bracket(g, f) for g in system.inputs)
    level4 = lie_bracket(first, second)
    level6 = lie_bracket(first, level4)
    level8 = lie_bracket(second, level6)
    return [NamedField("[X1, X2] (G4)", level4), NamedField("[X1, [X1, X2]] (G6)", level6),
            NamedField("[X2, [X1, [X1, X2]]] (G8)", level8)]


def analyze(model: str, state_text: str | None = None, depth: int | None = None) -> str:
    """The full text report for ``model`` at the state ``state_text`` (see :func:`parse_state`),
    with the filtration up to G_depth (``DEFAULT_DEPTH`` if None)."""
    depth = DEFAULT_DEPTH if depth is None else depth
    if depth < 2:
        raise ParameterError(f"--depth must be >= 2, got {depth}")
    system = control_affine(model)
    x = parse_state(system, state_text)
    lines = [f"rrrobot analyze {model}: x = ({', '.join(system.state_names)})",
             f"  rank tolerance: singular values of unit-length columns above {RANK_TOLERANCE:g} "
             "x the largest",
             *(f"  conserved: {c.name}, {c.description}" for c in system.conserved),
             f"  at x = ({', '.join(f'{v:g}' for v in x)}):"]
    result = accessibility(system, x, depth)
    lines += [*_ranks(result), _body_reach(system, result), *_unreachable(system, x, result)]
    n = system.position_count
    rest_states = {"at rest, legs horizontal": system.rest_state()}
    if any(x[n:]) and any(x[n - 2:n]):
        # The same pose at rest: rest is where the paper's rank claims change.
        rest_states = {"at rest, same pose": system.rest_state(x[:n]), **rest_states}
    for label, rest in rest_states.items():
        if rest == list(x):
            continue  # the state asked for
        lines.append(f"  {label}:")
        rest_result = accessibility(system, rest, depth)
        lines += [*_ranks(rest_result), _body_reach(system, rest_result),
                  *_unreachable(system, rest, rest_result)]
    if model not in shape_space.FIXED_BASE_MODELS:
        return "\n".join(lines)
    lines.append("  shape-space brackets at rest, legs horizontal "
                 "(X_i = [g_i, f]; component along each state direction):")
    for bracket in kinematic_brackets(system):
        value = field_matrix([bracket], system.rest_state())[:, 0]
        lines.append(f"    {bracket.name}: " + ", ".join(
            f"{n} {v:+.3e}" for n, v in zip(system.state_names, value, strict=True) if v != 0.0)
            if np.any(value) else f"    {bracket.name}: zero")
    if model == "yaw":
        lines += yaw_report(system, x)
    lines += shape_report(model)
    return "\n".join(lines)


def _pretty(expression: sp.Expr) -> str:
    return str(expression).replace("body_mass", "m_m").replace("leg_mass", "m_l") \
        .replace("leg_length", "l").replace("hip_offset", "b")


def _worst_cosine(covector: np.ndarray, columns: np.ndarray) -> float:
    """max |cos(angle)| between ``covector`` and the nonzero columns (0 if all vanish)."""
    norms = np.linalg.norm(columns, axis=0) * np.linalg.norm(covector)
    keep = norms > 0
    return float(np.max(np.abs(covector @ columns[:, keep]) / norms[keep], initial=0.0))


def yaw_report(system: ControlAffineSystem, x: Sequence[float]) -> list[str]:
    """The yaw model's claims of Sec. 2.2, one by one."""
    checks = yaw_claims.symbolic_checks()
    normal = yaw_claims.symbolic_yaw().normal()
    levels = filtration_levels(system, 3)
    g2, g3_added = field_matrix(levels[0] + levels[1], x), field_matrix(levels[2], x)
    derived_at_x = yaw_claims.numeric_normal()(x)
    printed_at_x = yaw_claims.numeric_normal(printed=True)(x)
    from_rest = accessibility(system, [*x[:3], yaw_claims.yaw_rate_at_zero_momentum(x), *x[4:]], 3)
    lines = ["  Sec. 2.2, claim by claim:",
             f"    1. [g1, g2] == 0 identically (symbolic): {checks.inputs_commute}",
             "    2. rank G2 = 5 exactly where p_yaw != 0: the position part of f, q_dot, lies in the "
             "span of those of [g1, f], [g2, f] (M^-1 e_phi1, M^-1 e_phi2) iff (M q_dot)_yaw = 0.",
             "       Same legs and leg rates with p_yaw = 0 (every motion from rest, Fig. 9's too): "
             + ", ".join(f"G{r.level} rank {r.rank}" for r in from_rest.ranks),
             f"       N(x) = dp_yaw / (m_l b l) annihilates f, g1, g2 identically (symbolic): "
             f"{checks.normal_annihilates_generators}; so it annihilates every bracket",
             "       N(x), derived, against eq. (3) as printed:"]
    for row in yaw_claims.compare_normals(normal, yaw_claims.paper_normal()):
        verdict = "agrees" if row.agrees else f"differs by {_pretty(row.difference)}"
        lines.append(f"       N{row.index} ({row.coordinate}): {_pretty(row.derived)}   [{verdict}]")
    lines += [f"       at x, max |cos(N, v)| over the fields v of G2: derived "
              f"{_worst_cosine(derived_at_x, g2):.1e}, printed {_worst_cosine(printed_at_x, g2):.1e}",
              f"    3. the {len(levels[2])} second-degree brackets of G3 against N: max |cos| "
              f"{_worst_cosine(derived_at_x, g3_added):.1e}; so span G3 = span G2 where G2 has "
              "rank 5 (at p_yaw = 0 with the legs moving G3 adds the direction G2 lacks; at rest G4 does)",
              "    4. N . x_dot = (1 / (m_l b l)) dp_yaw/dt = 0: row 1 of eq. (1), conservation of "
              "the yaw angular momentum about B"]
    horizontal = yaw_claims.at_legs_horizontal_and_rest(normal)
    printed_rest = yaw_claims.paper_normal_legs_horizontal_at_rest()
    from_eq3 = yaw_claims.at_legs_horizontal_and_rest(yaw_claims.paper_normal())
    lines += [f"    N at legs horizontal, at rest: N4 = {_pretty(sp.factor(horizontal[3]))}, the others 0",
              f"       printed N4 = {_pretty(printed_rest[3])}: derived / printed = "
              f"{_pretty(sp.simplify(horizontal[3] / printed_rest[3]))}; eq. (3) there gives the "
              f"derived value: {sp.simplify(from_eq3[3] - horizontal[3]) == 0}"]
    return lines


def shape_report(model: str) -> list[str]:
    """Connection, curvature, Stokes against a simulated loop, and the best loops."""
    conn = shape_space.connection(model)
    legs, duration, kinks = shape_space.polygon_loop(shape_space.square(0.0, math.pi / 2))
    simulated = integrate_prescribed_shape(Model(model), legs, duration, samples=3, breakpoints=kinks)
    stokes = shape_space.curvature_integral(conn, (0.0, 0.0), (math.pi / 2, math.pi / 2))
    lines = ["  shape space (connection at zero body momentum, roll = 0):",
             "    " + ("exact: p_yaw is conserved, so a loop's net yaw is the curvature integral"
                      if conn.exact else
                      "locked-momentum approximation: p_roll is not conserved (dT/droll != 0)")]
    for axis, name in enumerate(conn.body):
        lines.append(f"    {name}: loop [0, pi/2]^2 (yaw_bracket): curvature integral "
                     f"{stokes[axis] * 1e3:+.5f} mrad, simulated with the legs on the loop "
                     f"{simulated.body[-1, axis] * 1e3:+.5f} mrad")
    if not conn.exact:
        legs, duration, kinks = shape_space.polygon_loop(shape_space.square(0.0, math.pi / 2),
                                                         profile=shape_space.quintic_profile)
        other = integrate_prescribed_shape(Model(model), legs, duration, samples=3, breakpoints=kinks)
        lines.append("    the same loop with quintic instead of cubic moves: " + ", ".join(
            f"{name} {other.body[-1, axis] * 1e3:+.5f} mrad" for axis, name in enumerate(conn.body))
            + ": the path alone does not fix roll, so no connection gives it")
    else:
        square = shape_space.best_square(conn, 0)
        free, _ = shape_space.best_free_loop(conn, 0)
        assert square.low is not None and square.high is not None
        lines += [f"    best square [{square.low[0]:.2f}, {square.high[0]:.2f}] x "
                  f"[{square.low[1]:.2f}, {square.high[1]:.2f}]: {square.net * 1e3:+.4f} mrad per cycle",
                  f"    best loop of any shape (around one sign region of F): {free.net * 1e3:+.4f} mrad "
                  "per cycle"]
    return lines
