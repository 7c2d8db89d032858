"""The median of finite samples, without ``numpy.median``'s checks and dispatch (the reader's and
the reducer's hot path: a few medians of a few hundred samples per run file)."""

from __future__ import annotations

import numpy as np


def median_finite(a: np.ndarray) -> np.ndarray | float:
    """The median along the first axis of ``a`` (1-D: a float; 2-D: one per column).

    The value of ``numpy.median(a, axis=0)`` for finite ``a`` with at least one row: the middle
    order statistic, or the mean of the two middle ones (their sum halved, as ``numpy.median``
    computes it). NaN samples are not allowed (``numpy.median`` would return NaN, this a number).

    Parameters
    ----------
    a : numpy.ndarray
        1-D or 2-D, finite, at least one row.
    """
    m = len(a) // 2
    if len(a) % 2:
        mid = np.partition(a, m, axis=0)[m]
    else:
        p = np.partition(a, (m - 1, m), axis=0)
        mid = (p[m - 1] + p[m]) / 2.0
    return float(mid) if a.ndim == 1 else mid
