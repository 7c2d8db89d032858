"""Coverage of the reported expanded uncertainty against the virtual rig's truth (virtual_truth.csv).

The points table states ``torque_loss_u95_nm`` = k u_c with k = 2, "about 95 %" (docs/points-schema.md,
docs/reduction.md). Here the share of points whose true loss lies within +- u95 of the reduced
loss is counted over several independently seeded campaigns and compared with 95 % by an exact
two-sided binomial test.

Measured (seeds 1..4, 1000 points): 1000 of 1000 covered (binomial p = 9e-23 against 95 %);
error / u_c has a standard deviation of 0.27, not 1. The budget's largest part, the torque
sensors' accuracy class (0.05 % of 500 and 1500 N·m full scale, rectangular: median 0.16 N·m of
a median u_c of 0.18 N·m; without it k u_c still covers 99.2..100 % per seed), is a calibration
error the virtual rig does not make (its sensors have white noise only, which the repeat mean
averages), and the output-equipment part (the bound envelope's half-width / sqrt 3, the spread
of a single run's equipment loss) counts again the run-to-run equipment scatter that the repeat
part s / sqrt(n) already holds. So the rig's truth cannot confirm the stated 95 %: the test is an
expected failure until the rig realises the sensor class (or the budget changes), and ``strict``
makes it fail the day coverage agrees, so that the marker is removed then. Until then an
inflated k (2 -> 6) is caught by the documented relation u95 = 2 u_c, not by the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from benchkit.reduce.campaign import ReduceSettings, reduce_campaign
from benchkit.virtual.rig import RigConfig, write_campaign

#: independent campaigns: points of one campaign share its equipment curves, so several seeds
#: (1000 points) rather than one campaign's 250, enough to reject a coverage of 100 % against 95 %
SEEDS = (1, 2, 3, 4)
STATED_COVERAGE = 0.95  # docs: k = 2, "about 95 %"
ALPHA = 0.01  # significance of the two-sided binomial test
STATED_K = 2.0  # docs/points-schema.md: "expanded uncertainty, k = 2"


def _truth_per_point(folder: Path) -> pd.DataFrame:
    truth = pd.read_csv(folder / "virtual_truth.csv").merge(pd.read_csv(folder / "runs.csv"), on=["file", "kind"])
    cvt = truth[truth["kind"] == "cvt"]
    return (cvt.groupby(["ratio", "input_speed_rpm", "input_torque_nm"])
            .agg(loss_true_nm=("torque_loss_true_nm", "mean")).reset_index()
            .rename(columns={"ratio": "ratio_nominal", "input_speed_rpm": "input_speed_set_rpm",
                             "input_torque_nm": "input_torque_set_nm"}))


@pytest.fixture(scope="module")
def points(tmp_path_factory) -> pd.DataFrame:
    """Points of the paper-truth campaign at each seed, with the truth mean over each point's repeats."""
    frames = []
    for seed in SEEDS:
        root = tmp_path_factory.mktemp(f"coverage-{seed}")
        folder = Path(write_campaign(RigConfig.for_truth("paper", seed=seed), root / "raw")["path"])
        res = reduce_campaign(folder, root / "processed", ReduceSettings(workers=1))
        assert res.error is None
        p = pd.read_parquet(f"{res.out_dir}/points.parquet")
        frames.append(p.merge(_truth_per_point(folder), on=["ratio_nominal", "input_speed_set_rpm",
                                                            "input_torque_set_nm"]).assign(seed=seed))
    out = pd.concat(frames, ignore_index=True)
    assert len(out) == 250 * len(SEEDS)
    return out


def test_u95_is_k_2_times_the_combined_uncertainty(points):
    """The documented relation (not the truth): u95 = 2 u_c for the loss and the efficiency."""
    np.testing.assert_allclose(points["torque_loss_u95_nm"], STATED_K * points["torque_loss_u_combined_nm"],
                               rtol=1e-12, err_msg="torque_loss_u95_nm is not k = 2 times the combined uncertainty")
    np.testing.assert_allclose(points["efficiency_u95"], STATED_K * points["efficiency_u_combined"],
                               rtol=1e-12, err_msg="efficiency_u95 is not k = 2 times the combined uncertainty")


@pytest.mark.xfail(strict=True, reason="the budget over-covers the virtual rig's truth: 1000 of 1000 points "
                                       "(seeds 1..4); the rig does not realise the sensor accuracy class "
                                       "(module docstring)")
def test_truth_coverage_of_u95_matches_the_stated_95_percent(points):
    err = points["torque_loss_nm"] - points["loss_true_nm"]
    inside = err.abs() <= points["torque_loss_u95_nm"]
    n, k = len(points), int(inside.sum())
    test = stats.binomtest(k, n, STATED_COVERAGE)
    lo, hi = stats.binom.ppf(ALPHA / 2, n, STATED_COVERAGE), stats.binom.isf(ALPHA / 2, n, STATED_COVERAGE)
    assert test.pvalue >= ALPHA, (
        f"coverage of u95 on the rig's truth {k}/{n} = {k / n:.1%}; for {STATED_COVERAGE:.0%} the count lies in "
        f"[{lo:.0f}, {hi:.0f}] at alpha {ALPHA} (binomial p = {test.pvalue:.2g}); error / u_c has sd "
        f"{(err / points['torque_loss_u_combined_nm']).std():.2f}")
