"""Rows grouped by equal keys with numpy: the order ``DataFrame.groupby`` iterates in, at a fraction
of its cost, for the checks that loop over a campaign's ratios, torque sweeps or points."""

from __future__ import annotations

import numpy as np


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
    return np.split(rows, np.flatnonzero(change) + 1)


def sorted_by(values: np.ndarray) -> np.ndarray:
    """Positions that sort ``values`` ascending, NaN last: ``DataFrame.sort_values``' order (its
    default quicksort on the non-NaN values, ties included)."""
    nan = np.isnan(values)
    idx = np.flatnonzero(~nan)
    return np.concatenate([idx[values[idx].argsort(kind="quicksort")], np.flatnonzero(nan)])
