"""Rows grouped by equal keys, sort orders and medians with numpy: the groups ``DataFrame.groupby``
iterates and the numbers ``DataFrame.sort_values`` and ``np.median`` give, at a fraction of their
overhead, for the checks that loop over a campaign's ratios, torque sweeps or points."""

from __future__ import annotations

import numpy as np

from benchkit.io.robust import median_finite


def group_rows(*keys: np.ndarray) -> list[np.ndarray]:
    """Row positions of each group of equal ``keys``.

    Parameters
    ----------
    *keys : numpy.ndarray
        Float key columns of one length (a nominal ratio, a set speed ...).

    Returns
    -------
    list of numpy.ndarray
        One array of row positions per group, the groups in ascending key order and each group's
        rows in their order in the table: what ``DataFrame.groupby(keys)`` iterates. Rows with a NaN
        key are left out, as ``groupby`` leaves them out.
    """
    ok = np.ones(len(keys[0]), dtype=bool)
    for k in keys:
        ok &= ~np.isnan(k)
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return []
    order = np.lexsort([k[rows] for k in reversed(keys)])  # stable: a group keeps its rows' order
    rows = rows[order]
    change = np.zeros(rows.size - 1, dtype=bool)
    for k in keys:
        v = k[rows]
        change |= v[1:] != v[:-1]
    edges = [0, *(np.flatnonzero(change) + 1).tolist(), rows.size]
    return [rows[a:b] for a, b in zip(edges[:-1], edges[1:])]


def group_codes(groups: list[np.ndarray], n: int) -> np.ndarray:
    """Each of ``n`` rows' group number in ``groups`` (:func:`group_rows`), -1 for a row in none."""
    codes = np.full(n, -1, dtype=np.intp)
    for i, rows in enumerate(groups):
        codes[rows] = i
    return codes


def sorted_by(values: np.ndarray) -> np.ndarray:
    """Positions that sort ``values`` ascending, NaN last: ``DataFrame.sort_values``' order (its
    default quicksort on the non-NaN values, ties included)."""
    nan = np.isnan(values)
    idx = np.flatnonzero(~nan)
    return np.concatenate([idx[values[idx].argsort(kind="quicksort")], np.flatnonzero(nan)])


def median(v: np.ndarray) -> float:
    """``np.median`` of a 1-d array, the same number (:func:`benchkit.io.robust.median_finite`'s
    order statistics); NaN where ``v`` holds a NaN or is empty."""
    if v.size == 0 or np.isnan(v).any():
        return np.nan
    return float(median_finite(v))
