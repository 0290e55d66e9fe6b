"""Forward-mode automatic differentiation with nested dual numbers.

A Lie bracket [X, Y](x) = DY(x) X(x) - DX(x) Y(x) needs directional derivatives of the
fields, and a bracket of depth k needs derivatives of order k. Evaluating a field on dual
numbers x + eps v (eps^2 = 0) gives Y(x) + eps DY(x) v exactly, to rounding; nesting duals
(each level its own eps) gives the higher orders, so brackets of any depth come out exact,
without finite differences. Each :class:`Dual` carries the level of its infinitesimal, so
operands of different levels combine correctly (an inner-level dual is a constant to an
outer eps), avoiding "perturbation confusion".

Leaves are floats or NumPy arrays (a batch of states). Fields built with :func:`lambdify`
use this module's ``sin`` and ``cos`` and plain arithmetic, so they accept all three.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Union

import numpy as np
import sympy as sp

Scalar = Union[float, np.ndarray, "Dual"]
"""A real number, a batch of them, or a dual number over either."""


def level_of(value: object) -> int:
    """The level of the outermost infinitesimal in ``value`` (0 for plain numbers)."""
    return value.level if isinstance(value, Dual) else 0


class Dual:
    """value + eps * tangent, with eps^2 = 0 and eps the infinitesimal of ``level``."""

    __slots__ = ("level", "tangent", "value")
    # NumPy must not broadcast a Dual into an object array: array * dual defers to Dual.
    __array_ufunc__ = None

    def __init__(self, value: Scalar, tangent: Scalar, level: int) -> None:
        self.value = value
        self.tangent = tangent
        self.level = level

    def _parts(self, other: Scalar) -> tuple[Scalar, Scalar]:
        if isinstance(other, Dual) and other.level == self.level:
            return other.value, other.tangent
        return other, 0.0

    def _outer(self, other: object) -> bool:
        """True when ``other`` is a dual of a higher level: then ``other`` must do the work."""
        return isinstance(other, Dual) and other.level > self.level

    def __add__(self, other: Scalar) -> Any:
        if self._outer(other):
            return other + self
        value, tangent = self._parts(other)
        return Dual(self.value + value, self.tangent + tangent, self.level)

    __radd__ = __add__

    def __neg__(self) -> Dual:
        return Dual(-self.value, -self.tangent, self.level)

    def __sub__(self, other: Scalar) -> Any:
        return self + (-other)

    def __rsub__(self, other: Scalar) -> Any:
        return (-self) + other

    def __mul__(self, other: Scalar) -> Any:
        if self._outer(other):
            return other * self
        value, tangent = self._parts(other)
        return Dual(self.value * value, self.value * tangent + self.tangent * value, self.level)

    __rmul__ = __mul__

    def reciprocal(self) -> Dual:
        inverse = 1.0 / self.value
        return Dual(inverse, -self.tangent * inverse * inverse, self.level)

    def __truediv__(self, other: Scalar) -> Any:
        if self._outer(other):
            return self * other.reciprocal()  # type: ignore[union-attr]
        if isinstance(other, Dual) and other.level == self.level:
            return self * other.reciprocal()
        return Dual(self.value / other, self.tangent / other, self.level)

    def __rtruediv__(self, other: Scalar) -> Any:
        return self.reciprocal() * other

    def __pow__(self, exponent: float) -> Dual:
        if exponent == 2:
            square: Dual = self * self
            return square
        return Dual(self.value**exponent, exponent * self.value ** (exponent - 1) * self.tangent,
                    self.level)

    def __repr__(self) -> str:
        return f"Dual({self.value!r}, {self.tangent!r}, level={self.level})"


def sin(x: Scalar) -> Any:
    if isinstance(x, Dual):
        return Dual(sin(x.value), cos(x.value) * x.tangent, x.level)
    return np.sin(x)


def cos(x: Scalar) -> Any:
    if isinstance(x, Dual):
        return Dual(cos(x.value), -sin(x.value) * x.tangent, x.level)
    return np.cos(x)


def tangent_at(value: Scalar, level: int) -> Scalar:
    """The eps-coefficient of ``value`` for the infinitesimal of ``level`` (0 if it has none)."""
    if isinstance(value, Dual) and value.level == level:
        return value.tangent
    return 0.0


def value_at(value: Scalar, level: int) -> Scalar:
    """``value`` with the infinitesimal of ``level`` set to zero."""
    if isinstance(value, Dual) and value.level == level:
        return value.value
    return value


def lambdify(arguments: Sequence[sp.Symbol], expressions: Sequence[sp.Expr]) -> Callable[..., list[Any]]:
    """A function of ``arguments`` returning ``expressions``; works on floats, arrays and duals."""
    function = sp.lambdify(list(arguments), list(expressions),
                           modules=[{"sin": sin, "cos": cos}, "math"], cse=True)

    def evaluate(*values: Scalar) -> list[Any]:
        return list(function(*values))

    return evaluate


def solve(matrix: list[list[Scalar]], rhs: list[Scalar]) -> list[Scalar]:
    """matrix^-1 rhs by Gaussian elimination over any scalars (duals included).

    Without pivoting: the matrices solved here are mass matrices, symmetric positive definite,
    for which elimination without pivoting is stable.
    """
    n = len(rhs)
    a = [list(row) for row in matrix]
    y = list(rhs)
    for k in range(n):
        inverse_pivot = 1.0 / a[k][k]
        for i in range(k + 1, n):
            factor = a[i][k] * inverse_pivot
            for j in range(k + 1, n):
                a[i][j] = a[i][j] - factor * a[k][j]
            y[i] = y[i] - factor * y[k]
    x: list[Scalar] = [0.0] * n
    for i in reversed(range(n)):
        total = y[i]
        for j in range(i + 1, n):
            total = total - a[i][j] * x[j]
        x[i] = total / a[i][i]
    return x
