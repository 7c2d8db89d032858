"""Table lookups for code outside the time loop, on the simulator's own functions
(``benchkit.sim.physics``): the same numbers the loop uses, for scalars and arrays."""

from __future__ import annotations

import numpy as np

from benchkit.jit import python
from benchkit.sim import physics


def interp1(xs, ys, x: float) -> float:
    """Linear in ``x`` on the increasing axis ``xs``, clamped at the ends (as ``np.interp``)."""
    return float(python(physics.interp1)(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float), float(x)))


def bilinear(xs, ys, z, x: float, y: float) -> float:
    """Bilinear on the grid ``z[i][j]`` over axes ``xs`` x ``ys``, clamped at the edges."""
    return float(python(physics.bilinear)(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float),
                                  np.ascontiguousarray(z, dtype=float), float(x), float(y)))


def bilinear_array(xs, ys, z, x, y) -> np.ndarray:
    """:func:`bilinear` for arrays ``x``, ``y`` (broadcast against each other)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    out = physics.bilinear_many(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float),
                                np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(x.ravel()),
                                np.ascontiguousarray(y.ravel()))
    return out.reshape(x.shape)
