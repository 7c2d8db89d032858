"""Table lookup on arrays for code outside the time loop, on the simulator's own bilinear rule
(``benchkit.sim.physics.bilinear``): the same numbers the loop uses."""

from __future__ import annotations

import numpy as np

from benchkit.sim import physics


def bilinear_array(xs, ys, z, x, y) -> np.ndarray:
    """``physics.bilinear`` at every point of the arrays ``x``, ``y`` (broadcast against each other)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    out = physics.bilinear_many(
        np.asarray(xs, dtype=float),
        np.asarray(ys, dtype=float),
        np.ascontiguousarray(z, dtype=float),
        np.ascontiguousarray(x.ravel()),
        np.ascontiguousarray(y.ravel()),
    )
    return out.reshape(x.shape)
