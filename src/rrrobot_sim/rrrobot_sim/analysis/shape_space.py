"""Shape-space picture of the fixed-base models: connection, curvature, Stokes, best loops.

With the body momentum zero, the body rows of M(q) q_dot give the body velocity from the leg
(shape) velocities: M_bb theta_dot + M_bs phi_dot = 0, so theta_dot = A(theta, phi) phi_dot
with A = -M_bb^-1 M_bs, the local connection. For ``yaw`` this is exact: p_yaw is conserved,
so a motion from rest keeps it zero, and A depends on phi only (abelian): the net yaw of a
closed leg loop is the line integral of A, which by Stokes is the integral of the curvature
F = dA2/dphi1 - dA1/dphi2 over the area the loop encloses (counter-clockwise in the
(phi1, phi2) plane), exactly, at any amplitude and any timing.

For ``roll_yaw`` only p_yaw is conserved. Roll is not cyclic (M depends on it): p_roll changes
at the rate dT/droll = -m_l l yaw_rate (l (phi1_rate + phi2_rate) + b yaw_rate (sin phi1 -
sin phi2) + b roll_rate (cos phi1 - cos phi2)) at roll = 0, the yaw rate times the legs' pitch
momentum. Setting both momenta to zero still gives a connection A(roll, phi), right to first
order (one leg move), and its curvature at roll = 0, the vertical part of the bracket of the
horizontal lifts X_i = d/dphi_i + A_i(theta, phi) d/dtheta,

    F = dA_2/dphi1 - dA_1/dphi2 + sum_c (A_c1 dA_2/dtheta_c - A_c2 dA_1/dtheta_c);

but over a loop the drift of p_roll moves the body by the same order (the enclosed area) as F
does, so F is not the loop's net roll (nor, through the roll rate in p_yaw, its net yaw): the
comparison with simulated loops is part of the report.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy import ndimage

from rrrobot_sim.analysis.systems import fixed_base_equations, parameter_values
from rrrobot_sim.parameters import ParameterError, RobotParameters
from rrrobot_sim.prescribed import LegTrajectory

FloatArray = NDArray[np.float64]
FIXED_BASE_MODELS = ("yaw", "roll_yaw")
"""The models with a shape-space picture: the body pinned at B, no gravity."""


@dataclass(frozen=True, eq=False)
class Connection:
    """The locked-momentum connection of one fixed-base model.

    Attributes
    ----------
    model:
        ``yaw`` or ``roll_yaw``.
    body:
        Body coordinate names, e.g. ("roll", "yaw").
    exact:
        True when every body momentum is conserved (``yaw``): then a loop's net motion is the
        curvature integral exactly; for ``roll_yaw`` the curvature is only the locked-momentum
        part of the answer (see the module docstring).
    symbolic_connection, symbolic_curvature:
        A(phi1, phi2), shape (n_body, 2), and F(phi1, phi2), shape (n_body, 1), at roll = 0.
    """

    model: str
    body: tuple[str, ...]
    exact: bool
    symbolic_connection: sp.Matrix
    symbolic_curvature: sp.Matrix
    _connection: Callable[..., Any] = field(repr=False)
    _curvature: Callable[..., Any] = field(repr=False)

    def connection(self, phi1: float, phi2: float) -> FloatArray:
        """A at (phi1, phi2), shape (n_body, 2), rad per rad."""
        return np.array(self._connection(phi1, phi2), dtype=float)

    def curvature(self, phi1: FloatArray | float, phi2: FloatArray | float) -> FloatArray:
        """F at (phi1, phi2), shape (n_body, *broadcast shape), rad per rad^2."""
        values = self._curvature(phi1, phi2)
        shape = np.broadcast(np.asarray(phi1), np.asarray(phi2)).shape
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), shape) for v in values])


@functools.cache
def connection(model: str, parameters: RobotParameters | None = None) -> Connection:
    """The locked-momentum connection and its curvature for ``yaw`` or ``roll_yaw``."""
    if model not in FIXED_BASE_MODELS:
        raise ParameterError(f"no shape-space connection for model {model!r}; "
                             f"fixed-base models: {', '.join(FIXED_BASE_MODELS)}")
    with_roll = model == "roll_yaw"
    q, _qd, mass, _bias = fixed_base_equations(with_roll)
    body = len(q) - 2
    values = parameter_values(parameters or RobotParameters())
    mass = mass.subs(values)
    body_block = mass[:body, :body]
    # adjugate / determinant: sympy's default inverse is far slower on these entries.
    local = -body_block.adjugate() / body_block.det(method="berkowitz") * mass[:body, body:]
    phi = q[body:]
    curvature = []
    for row in range(body):
        f = sp.diff(local[row, 1], phi[0]) - sp.diff(local[row, 0], phi[1])
        for c in range(body):
            f += local[c, 0] * sp.diff(local[row, 1], q[c]) - local[c, 1] * sp.diff(local[row, 0], q[c])
        curvature.append(f)
    at_zero_roll = {q[0]: 0} if with_roll else {}
    names = ("roll", "yaw") if with_roll else ("yaw",)
    phi1, phi2 = sp.symbols("phi1 phi2")
    rename = {**at_zero_roll, phi[0]: phi1, phi[1]: phi2}
    local, curvature_matrix = local.subs(rename), sp.Matrix(curvature).subs(rename)
    return Connection(model, names, not with_roll, local, curvature_matrix,
                      sp.lambdify((phi1, phi2), local, "numpy"),
                      sp.lambdify((phi1, phi2), list(curvature_matrix), "numpy"))


def curvature_integral(conn: Connection, low: Sequence[float], high: Sequence[float],
                       points: int = 48) -> FloatArray:
    """Integral of F over the rectangle low <= phi <= high (Gauss-Legendre), per body axis."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    half = (np.asarray(high) - np.asarray(low)) / 2
    mid = (np.asarray(high) + np.asarray(low)) / 2
    p1 = mid[0] + half[0] * nodes
    p2 = mid[1] + half[1] * nodes
    grid = conn.curvature(p1[:, None], p2[None, :])
    result: FloatArray = np.einsum("bij,i,j->b", grid, weights, weights) * half[0] * half[1]
    return result


Profile = Callable[[float], tuple[float, float, float]]
"""u in [0, 1] -> (s, ds/du, d2s/du2) of a rest-to-rest move from s = 0 to s = 1."""


def cubic_profile(u: float) -> tuple[float, float, float]:
    """s = 3u^2 - 2u^3: the square gaits' moves."""
    return 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u


def quintic_profile(u: float) -> tuple[float, float, float]:
    """s = 10u^3 - 15u^4 + 6u^5: the same path with another timing (zero end accelerations too)."""
    return (10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4,
            60 * u - 180 * u**2 + 120 * u**3)


def polygon_loop(vertices: Sequence[tuple[float, float]], move_time: float = 1.0,
                 profile: Profile = cubic_profile) -> tuple[LegTrajectory, float, tuple[float, ...]]:
    """Legs visiting ``vertices`` in order and back to the first, one straight move each.

    Each move follows ``profile`` in ``move_time`` seconds (the yaw model's net yaw depends on
    the path only; roll_yaw's net roll does not). Returns (trajectory, duration, breakpoints).
    """
    corners = [np.asarray(v, dtype=float) for v in vertices]
    edges = list(zip(corners, corners[1:] + corners[:1], strict=True))

    def legs(t: float) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        k = min(int(t / move_time), len(edges) - 1)
        start, end = edges[k]
        s, ds, dds = profile(min(max(t / move_time - k, 0.0), 1.0))
        delta = end - start
        pos, vel, acc = start + s * delta, ds / move_time * delta, dds / move_time**2 * delta
        return (pos[0], pos[1]), (vel[0], vel[1]), (acc[0], acc[1])

    duration = move_time * len(edges)
    return legs, duration, tuple(move_time * k for k in range(1, len(edges)))


def square(low: float, high: float, low2: float | None = None, high2: float | None = None
           ) -> list[tuple[float, float]]:
    """Corners of the counter-clockwise rectangle [low, high] x [low2, high2] (leg 1 moves first)."""
    low2 = low if low2 is None else low2
    high2 = high if high2 is None else high2
    return [(low, low2), (high, low2), (high, high2), (low, high2)]


@dataclass(frozen=True)
class BestLoop:
    """A loop that maximizes |net body motion| per cycle along one body axis.

    Attributes
    ----------
    axis:
        Body coordinate it is best for.
    net:
        Predicted net motion of that axis per cycle (counter-clockwise), rad.
    low, high:
        For squares: the corners (phi1, phi2) of the best square, rad.
    region:
        For the free-form loop: a boolean mask over ``grid`` of the enclosed region.
    """

    axis: str
    net: float
    low: tuple[float, float] | None = None
    high: tuple[float, float] | None = None
    region: NDArray[np.bool_] | None = None


def curvature_grid(conn: Connection, points: int = 241) -> tuple[FloatArray, FloatArray]:
    """(phi, F) with phi a uniform grid over [-pi, pi] and F shape (n_body, points, points),
    F[b, i, j] at (phi1 = phi[j], phi2 = phi[i]) (image layout: rows are phi2)."""
    phi = np.linspace(-math.pi, math.pi, points)
    return phi, conn.curvature(phi[None, :], phi[:, None])


def best_square(conn: Connection, axis: int, step: float = 0.02) -> BestLoop:
    """The axis-aligned square (side up to 2 pi) whose enclosed curvature is largest.

    A summed-area table over one and a half periods finds the best square on a grid of
    ``step``; Gauss-Legendre quadrature then gives its value.
    """
    phi = np.arange(-2 * math.pi, 2 * math.pi + step / 2, step)
    mid = (phi[:-1] + phi[1:]) / 2
    cells = conn.curvature(mid[None, :], mid[:, None])[axis] * step * step
    table = np.zeros((mid.size + 1, mid.size + 1))
    table[1:, 1:] = cells.cumsum(0).cumsum(1)
    best = (0.0, 0, 0, 0)
    inside = np.nonzero((mid >= -math.pi) & (mid < math.pi))[0]
    for side in range(1, int(2 * math.pi / step)):
        i0 = inside[inside + side <= mid.size]
        sums = (table[i0[:, None] + side, i0[None, :] + side] - table[i0[:, None], i0[None, :] + side]
                - table[i0[:, None] + side, i0[None, :]] + table[i0[:, None], i0[None, :]])
        k = np.unravel_index(np.argmax(np.abs(sums)), sums.shape)
        # Squares [0, a]^2 and [0, 2 pi - a]^2 enclose the same curvature in the yaw model (F is
        # odd about phi = pi in each leg); the margin, above the grid's error, keeps the smaller.
        if abs(sums[k]) > abs(best[0]) * (1 + 1e-3):
            best = (float(sums[k]), int(i0[k[1]]), int(i0[k[0]]), side)
    _, j, i, side = best
    low = (float(phi[j]), float(phi[i]))
    high = (float(phi[j + side]), float(phi[i + side]))
    net = float(curvature_integral(conn, low, high)[axis])
    return BestLoop(conn.body[axis], net, low=low, high=high)


def best_free_loop(conn: Connection, axis: int, points: int = 241) -> tuple[BestLoop, FloatArray]:
    """The loop around the sign region of F with the largest |integral|: no loop does better.

    Any loop's net motion is the integral of F over what it encloses, so the best loop
    encloses exactly one region where F keeps its sign, bounded by F = 0. Returns the loop
    (``region`` a mask over the grid) and the grid phi.
    """
    phi, grid = curvature_grid(conn, points)
    values = grid[axis]
    cell = (phi[1] - phi[0]) ** 2
    best = BestLoop(conn.body[axis], 0.0)
    for sign in (1.0, -1.0):
        labels, count = ndimage.label(sign * values > 0)
        for label in range(1, count + 1):
            mask = labels == label
            # A region touching the border continues in the next period: not a closed region
            # of this cell, and the periodic copies are found inside it anyway.
            if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
                continue
            net = float(values[mask].sum() * cell)
            if abs(net) > abs(best.net):
                best = BestLoop(conn.body[axis], net, region=mask)
    return best, phi
