"""Scalar table lookups of the virtual drum's car (its own, for its time loop).

Plain floats and ``bisect`` on tuples: the drum's loop calls these tens of thousands of times
per test, where per-call numpy dispatch would dominate. Values beyond a table's axis are held
at the edge.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass


def cell(axis: tuple[float, ...], x: float) -> tuple[int, float]:
    """Index k and weight w of x in ``axis`` so that x = (1 - w) axis[k] + w axis[k + 1], held at the ends.

    Parameters
    ----------
    axis : tuple of float
        Increasing grid values, at least two.
    x : float
        The value to place on the grid (beyond the ends: the end cell, w 0 or 1).

    Returns
    -------
    k : int
        Index of the cell's left node, 0 .. len(axis) - 2.
    w : float
        Weight of the right node, 0..1 [-].
    """
    if x <= axis[0]:
        return 0, 0.0
    if x >= axis[-1]:
        return len(axis) - 2, 1.0
    k = bisect_right(axis, x) - 1
    return k, (x - axis[k]) / (axis[k + 1] - axis[k])


@dataclass(frozen=True)
class Curve:
    """y(x), piecewise linear on increasing ``x``."""

    x: tuple[float, ...]
    y: tuple[float, ...]

    def __post_init__(self):
        if len(self.x) != len(self.y) or len(self.x) < 2:
            raise ValueError("a curve needs at least 2 points and as many y as x")
        if any(b <= a for a, b in zip(self.x, self.x[1:])):
            raise ValueError("curve x must increase")

    def __call__(self, x: float) -> float:
        k, w = cell(self.x, x)
        return self.y[k] + w * (self.y[k + 1] - self.y[k])


@dataclass(frozen=True)
class Table:
    """z(x, y) on a full grid, bilinear; ``z[a][b]`` belongs to ``x[a]``, ``y[b]``."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    z: tuple[tuple[float, ...], ...]

    def __post_init__(self):
        if len(self.z) != len(self.x) or any(len(row) != len(self.y) for row in self.z):
            raise ValueError("table z must have one row per x and one value per y")
        for ax in (self.x, self.y):
            if len(ax) < 2 or any(b <= a for a, b in zip(ax, ax[1:])):
                raise ValueError("table axes need at least 2 increasing values")

    def __call__(self, x: float, y: float) -> float:
        a, u = cell(self.x, x)
        b, v = cell(self.y, y)
        r0, r1 = self.z[a], self.z[a + 1]
        lo = r0[b] + v * (r0[b + 1] - r0[b])
        hi = r1[b] + v * (r1[b + 1] - r1[b])
        return lo + u * (hi - lo)

    def mapped(self, fn) -> Table:
        """The table with fn(x, y, z) in place of every z."""
        return Table(
            self.x, self.y, tuple(tuple(fn(xa, yb, z) for yb, z in zip(self.y, row)) for xa, row in zip(self.x, self.z))
        )
