"""The numpy groups, sort orders and medians the campaign checks use give what pandas and numpy give
(the checks were written on ``DataFrame.groupby``, ``sort_values`` and ``np.median``; their results,
every reason text included, must not move by a bit): pandas and numpy are the reference here."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchkit.reduce.grouping import group_codes, group_rows, median, sorted_by


def _keys(rng, n):
    """Grid-like float keys with repeats, rows shuffled, and a few NaN keys (groupby leaves those out)."""
    ratio = rng.choice([0.378, 0.7, 1.05, 2.631], size=n)
    speed = rng.choice([1000.0, 1500.0, 2000.0], size=n)
    torque = rng.choice([20.0, 80.0, 140.0, 200.0], size=n)
    for k in (ratio, speed, torque):
        k[rng.choice(n, size=3, replace=False)] = np.nan
    return ratio, speed, torque


@pytest.mark.parametrize("n_keys", [1, 2, 3])
def test_groups_are_groupby_s_in_its_order_with_the_rows_in_theirs(n_keys):
    rng = np.random.default_rng(26)
    keys = _keys(rng, 400)[:n_keys]
    frame = pd.DataFrame({f"k{i}": k for i, k in enumerate(keys)})
    expected = [g.index.to_numpy() for _, g in frame.groupby([f"k{i}" for i in range(n_keys)])]
    got = group_rows(*keys)
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        assert a.tolist() == b.tolist()  # the same rows, in the same order


def test_group_codes_number_the_groups_and_mark_the_rest():
    ratio, speed, _ = _keys(np.random.default_rng(1), 200)
    groups = group_rows(ratio, speed)
    codes = group_codes(groups, len(ratio))
    expected = pd.DataFrame({"r": ratio, "n": speed}).groupby(["r", "n"]).ngroup().to_numpy()
    assert codes.tolist() == np.nan_to_num(expected, nan=-1).tolist()  # ngroup: NaN for a NaN key, here -1


def test_no_rows_no_groups():
    assert group_rows(np.array([]), np.array([])) == []
    assert group_rows(np.array([np.nan, np.nan])) == []


def test_sort_order_is_sort_values_s_ties_and_nan_included():
    rng = np.random.default_rng(7)
    # long enough that numpy's quicksort is not an insertion sort (it is unstable on ties then)
    v = rng.choice([1.0, 2.0, 3.0, np.nan], size=200)
    expected = pd.DataFrame({"v": v}).sort_values("v").index.to_numpy()
    assert sorted_by(v).tolist() == expected.tolist()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 8, 30, 31, 435])
def test_median_is_numpy_s_to_the_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        v = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6)
        assert median(v) == np.median(v)  # exact: the same order statistics, the same mean of two


def test_median_of_a_nan_is_nan_and_of_nothing_nan():
    for v in (np.array([1.0, np.nan, 2.0, 3.0, 0.5]), np.array([1.0, np.nan, 2.0, 3.0])):  # odd, even
        assert np.isnan(median(v)) and np.isnan(np.median(v))
    assert np.isnan(median(np.array([])))


def test_the_robust_fit_s_convergence_test_is_allclose_s():
    from benchkit.reduce.surface import _converged

    rng = np.random.default_rng(3)
    for trial in range(3000):
        old = rng.normal(size=6)
        step = rng.choice([0.0, 1e-11, 1e-10, 2e-10, 1e-9], size=6) * rng.choice([-1.0, 1.0], size=6)
        new = old * (1.0 + step) + rng.choice([0.0, 1e-13, 1e-12, 3e-12], size=6)
        if trial % 10 == 0:
            new[0], old[0] = rng.choice([np.inf, 1.0]), rng.choice([np.inf, -np.inf, np.nan])
        assert _converged(new, old) == np.allclose(new, old, rtol=1e-10, atol=1e-12)
    # at the edge: within atol + rtol |new| of 0, not within atol + rtol |old| (allclose is relative to old)
    new, old = np.array([1.00000000005e-12]), np.array([0.0])
    assert _converged(new, old) == np.allclose(new, old, rtol=1e-10, atol=1e-12) is False
