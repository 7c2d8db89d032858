"""``settle_index`` and ``drift_test`` against their definitions written out here with numpy's
median and mean (module docstring of ``benchkit.reduce.steady``): the same index, and the same
drift statistics to the bit, on windows with transients in any channel and constant channels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from benchkit.reduce.steady import SteadyRule, drift_test, settle_index

RULE = SteadyRule()


def _settle_by_definition(x: np.ndarray, rule: SteadyRule) -> int:
    """The last first-half sample outside the band of the second half's median, plus one."""
    x = x.reshape(len(x), -1)
    half = len(x) // 2
    ref = np.median(x[half:], axis=0)
    noise = 1.4826 * np.median(np.abs(x[half:] - ref), axis=0)
    band = np.maximum(np.maximum(rule.noise_k * noise, rule.rel_band * np.abs(ref)), rule.abs_band)
    outside = [k for k in range(half) if (np.abs(x[k] - ref) > band).any()]
    return outside[-1] + 1 if outside else 0


def _windows():
    rng = np.random.default_rng(11)
    level = np.array([2000.0, 80.0, 1900.0, 150.0])
    for n in (4, 5, 40, 199, 200):
        for case in range(8):
            x = level + rng.normal(0, [2.0, 0.1, 2.0, 0.3], (n, 4))
            j = case % 4
            if case >= 4:  # a first-order transient in channel j only, of a few per cent
                x[:, j] += 0.05 * level[j] * np.exp(-np.arange(n) / (n / 10))
            yield n, case, x
    yield 200, "constant", np.tile(level, (200, 1))
    c = 1000.0 + np.zeros((200, 2))
    c[:, 1] += np.arange(200) * 1e-3  # one constant, one pure ramp: no noise in either
    yield 200, "noiseless", c


@pytest.mark.parametrize("n, case, x", list(_windows()))
def test_settle_index_is_its_definition(n, case, x):
    assert settle_index(x, RULE) == _settle_by_definition(x, RULE)


@pytest.mark.parametrize("n, case, x", [w for w in _windows() if w[0] >= 4])
def test_drift_test_is_its_definition(n, case, x):
    k = np.arange(n, dtype=float) - 0.5 * (n - 1)
    mean = np.add.reduce(x, axis=0) / n
    sxx = n * (n * n - 1) / 12.0
    slope = (k @ (x - mean)) / sxx
    resid = (x - mean) - k[:, None] * slope
    ss = np.einsum("ij,ij->j", resid, resid)
    lag = np.einsum("ij,ij->j", resid[1:], resid[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.minimum(np.maximum(lag / ss, 0.0), 0.95)
        se = np.sqrt(ss / (n - 2) / sxx * (1.0 + rho) / (1.0 - rho))
        t = np.abs(slope) / se
    t = np.where(ss > 0, t, np.where(slope != 0, np.inf, 0.0))  # no noise: any trend is a drift
    got = drift_test(x, RULE.drift_alpha)
    for a, b in ((got.mean, mean), (got.drift, slope * (n - 1)), (got.se, se * (n - 1)), (got.t, t),
                 (got.sd, np.sqrt((ss + slope * slope * sxx) / (n - 1)))):
        assert a.tobytes() == b.tobytes()
    assert got.critical == float(stats.t.ppf(1.0 - RULE.drift_alpha / 2.0, n - 2))
