"""Lie brackets and the paper's filtration G1 ⊂ G2 ⊂ G3 ..., with numerical ranks.

The filtration (paper Sec. 2.2, after its ref. [18]): G1 = span{f, g1, g2} and
G_i = G_{i-1} + span [G1, G_{i-1}]. Level i adds the brackets [X, B] of a generator X of G1
with a bracket B added at level i - 1 (the others are already in G_{i-1}); at level 2 these
are [g1, f], [g2, f] and [g1, g2], in the paper's order.

Convention: [X, Y] = DY X - DX Y, for which the flow commutator
exp(-hY) exp(-hX) exp(hY) exp(hX) (x) = x + h^2 [X, Y](x) + O(h^3).

Ranks are numerical: the columns are scaled to unit length (state coordinates mix radians
and radians per second, and deeper brackets grow by orders of magnitude, so raw singular
values compare units, not directions), a column below ``ZERO_FIELD`` of the largest is a
zero field, and the rank counts the singular values above ``RANK_TOLERANCE`` times the largest.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrrobot_sim.analysis import jets
from rrrobot_sim.analysis.systems import ControlAffineSystem, VectorField

RANK_TOLERANCE = 1e-8
"""Relative singular-value threshold of the numerical rank (on unit columns)."""
ZERO_FIELD = 1e-12
"""A field whose norm is below this fraction of the largest at the same state counts as zero."""


def lie_bracket(first: VectorField, second: VectorField) -> VectorField:
    """[X, Y] = DY X - DX Y, with the derivatives by dual numbers (exact to rounding)."""

    def field(x: Sequence[Any]) -> list[Any]:
        level = 1 + max(jets.level_of(v) for v in x)
        along_first = first(x)
        second_dual = second([jets.Dual(v, d, level) for v, d in zip(x, along_first, strict=True)])
        second_value = [jets.value_at(v, level) for v in second_dual]
        first_dual = first([jets.Dual(v, d, level) for v, d in zip(x, second_value, strict=True)])
        return [jets.tangent_at(a, level) - jets.tangent_at(c, level)
                for a, c in zip(second_dual, first_dual, strict=True)]

    return field


@dataclass(frozen=True)
class NamedField:
    """A vector field and its name in bracket notation, e.g. ``[f, [g1, f]]``."""

    name: str
    field: VectorField


def generators(system: ControlAffineSystem) -> list[NamedField]:
    """f, g1, g2: the generators of G1."""
    return [NamedField("f", system.drift),
            *(NamedField(f"g{i + 1}", g) for i, g in enumerate(system.inputs))]


def filtration_levels(system: ControlAffineSystem, depth: int) -> list[list[NamedField]]:
    """The fields each level of the filtration adds, levels 1 .. ``depth``."""
    base = generators(system)
    drift, inputs = base[0], base[1:]
    levels = [base]
    if depth >= 2:
        second = [NamedField(f"[{g.name}, f]", lie_bracket(g.field, drift.field)) for g in inputs]
        second += [NamedField(f"[{a.name}, {c.name}]", lie_bracket(a.field, c.field))
                   for k, a in enumerate(inputs) for c in inputs[k + 1:]]
        levels.append(second)
    for _ in range(3, depth + 1):
        levels.append([NamedField(f"[{x.name}, {y.name}]", lie_bracket(x.field, y.field))
                       for x in base for y in levels[-1]])
    return levels


@dataclass(frozen=True)
class LevelRank:
    """Rank of G_level at one state.

    Attributes
    ----------
    level:
        i of G_i.
    rank:
        Numerical rank of the span of the level's fields.
    singular_values:
        Of the unit-scaled nonzero columns, descending.
    zero_fields:
        Names of the fields that vanish at this state.
    axis_residuals:
        Per state coordinate, the distance of its unit direction from the span (0: reachable
        to first order along this level's fields).
    """

    level: int
    rank: int
    singular_values: tuple[float, ...]
    zero_fields: tuple[str, ...]
    axis_residuals: tuple[float, ...]


def numerical_rank(columns: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(rank, singular values, mask of nonzero columns, orthonormal basis of the span as
    columns) of the unit-scaled columns."""
    norms = np.linalg.norm(columns, axis=0)
    nonzero = norms > ZERO_FIELD * max(float(norms.max()), np.finfo(float).tiny)
    if not nonzero.any():
        return 0, np.zeros(0), nonzero, np.zeros((columns.shape[0], 0))
    left, sigma, _ = np.linalg.svd(columns[:, nonzero] / norms[nonzero], full_matrices=False)
    rank = int(np.sum(sigma > RANK_TOLERANCE * sigma[0]))
    return rank, sigma, nonzero, left[:, :rank]


def field_matrix(fields: Sequence[NamedField], x: Sequence[float]) -> np.ndarray:
    """Columns field(x), one per field."""
    return np.column_stack([np.array([float(v) for v in f.field(list(x))]) for f in fields])


@dataclass(frozen=True)
class Accessibility:
    """The filtration at one state.

    Attributes
    ----------
    ranks:
        Per level, G1 first.
    bound:
        dim x minus the number of conserved quantities: no bracket can exceed it.
    saturation:
        The first level whose rank reaches ``bound`` (None if none up to the computed depth).
    unreachable:
        Orthonormal basis of the directions normal to the last level computed, as rows.
    """

    ranks: tuple[LevelRank, ...]
    bound: int
    saturation: int | None
    unreachable: np.ndarray

    def first_level_spanning(self, axis: int, tolerance: float = 1e-9) -> int | None:
        """The first level whose span holds the unit direction of state coordinate ``axis``."""
        return next((r.level for r in self.ranks if r.axis_residuals[axis] < tolerance), None)


def accessibility(system: ControlAffineSystem, x: Sequence[float], depth: int) -> Accessibility:
    """Ranks of G1 .. G_depth at ``x``; stops early once the conservation bound is reached."""
    bound = system.dimension - len(system.conserved)
    ranks = []
    columns: list[np.ndarray] = []
    names: list[str] = []
    saturation = None
    for level, fields in enumerate(filtration_levels(system, depth), start=1):
        # Build each level only when needed: deep levels cost exponentially more.
        columns.append(field_matrix(fields, x))
        names += [f.name for f in fields]
        matrix = np.hstack(columns)
        rank, sigma, nonzero, basis = numerical_rank(matrix)
        zero = tuple(n for n, keep in zip(names, nonzero, strict=True) if not keep)
        axes = np.eye(system.dimension)
        residuals = np.linalg.norm(axes - basis @ (basis.T @ axes), axis=0)
        ranks.append(LevelRank(level, rank, tuple(float(s) for s in sigma), zero,
                               tuple(float(r) for r in residuals)))
        if rank >= bound:
            saturation = level
            break
    # The normal space: the complement of the last span, from a full SVD of the same columns.
    scaled = matrix[:, nonzero] / np.linalg.norm(matrix[:, nonzero], axis=0)
    left, _, _ = np.linalg.svd(scaled)
    unreachable = left[:, ranks[-1].rank:].T
    return Accessibility(tuple(ranks), bound, saturation, unreachable)


def condition_numbers(fields: Sequence[NamedField], states: np.ndarray) -> np.ndarray:
    """sigma_max / sigma_min of the raw matrix [field(x) ...] at each row x of ``states``.

    Raw, as the paper's Fig. 9 plots it: SI units (rad, rad/s), no column scaling; infinite
    where the matrix drops rank. The fields are evaluated once on the whole batch.
    """
    columns = [np.broadcast_to(np.asarray(v, dtype=float), (states.shape[0],))
               for f in fields for v in f.field(list(states.T))]
    matrices = np.stack(columns, axis=-1).reshape(states.shape[0], len(fields), -1).transpose(0, 2, 1)
    sigma = np.linalg.svd(matrices, compute_uv=False)
    with np.errstate(divide="ignore"):
        result: np.ndarray = np.where(sigma[:, -1] > 0, sigma[:, 0] / sigma[:, -1], np.inf)
    return result
