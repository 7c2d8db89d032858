"""Table interpolation for the time loop: scalar (plain floats, ``bisect``) and array forms.

Both clamp at the table's edges, so a table is held constant beyond its axes; the scalar and
array forms give the same numbers (``tests/sim/test_batch.py`` relies on it).
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np


def interp1(xs: list[float], ys: list[float], x: float) -> float:
    """Linear in ``x`` on the increasing axis ``xs``, clamped at the ends (as ``np.interp``)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    k = bisect_right(xs, x) - 1
    return ys[k] + (x - xs[k]) / (xs[k + 1] - xs[k]) * (ys[k + 1] - ys[k])


def bilinear(xs: list[float], ys: list[float], z: list[list[float]], x: float, y: float) -> float:
    """Bilinear on the grid ``z[i][j]`` over axes ``xs`` x ``ys``, clamped at the edges."""
    x = min(max(x, xs[0]), xs[-1])
    y = min(max(y, ys[0]), ys[-1])
    i = min(bisect_right(xs, x) - 1, len(xs) - 2)
    j = min(bisect_right(ys, y) - 1, len(ys) - 2)
    u = (x - xs[i]) / (xs[i + 1] - xs[i])
    w = (y - ys[j]) / (ys[j + 1] - ys[j])
    return ((1 - u) * (1 - w) * z[i][j] + u * (1 - w) * z[i + 1][j]
            + (1 - u) * w * z[i][j + 1] + u * w * z[i + 1][j + 1])


def bilinear_array(xs, ys, z, x, y):
    """:func:`bilinear` for arrays ``x``, ``y`` (broadcast)."""
    xs, ys, z = np.asarray(xs), np.asarray(ys), np.asarray(z)
    x = clip(x, xs[0], xs[-1])
    y = clip(y, ys[0], ys[-1])
    i = clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    j = clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2)
    u = (x - xs[i]) / (xs[i + 1] - xs[i])
    w = (y - ys[j]) / (ys[j + 1] - ys[j])
    return (1 - u) * (1 - w) * z[i, j] + u * (1 - w) * z[i + 1, j] + (1 - u) * w * z[i, j + 1] + u * w * z[i + 1, j + 1]


def clip(x, lo, hi):
    """``np.clip`` without its Python-level overhead: ``minimum(maximum(x, lo), hi)``, the same
    values (NumPy documents np.clip as this), for the batch loop's thousands of calls per cycle."""
    return np.minimum(np.maximum(x, lo), hi)
