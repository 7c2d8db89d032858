"""``median_finite`` against numpy's median (the reference): the same value to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from benchkit.io.robust import median_finite


@pytest.mark.parametrize("n", [1, 2, 3, 4, 99, 100, 101])
def test_the_value_of_numpy_median(n):
    rng = np.random.default_rng(n)
    for a in (rng.normal(size=n), rng.normal(size=(n, 4)), np.round(rng.normal(size=(n, 3)), 1)):
        got, want = median_finite(a), np.median(a, axis=0)
        assert np.asarray(got).tobytes() == np.asarray(want).tobytes()
        assert isinstance(got, float) == (a.ndim == 1)


def test_even_count_halves_the_sum_of_the_middle_two():
    assert median_finite(np.array([4.0, 1.0, 3.0, 2.0])) == 2.5  # (2 + 3) / 2 by hand
    assert median_finite(np.array([5.0, 1.0, 3.0])) == 3.0
