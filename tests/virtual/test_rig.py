"""The virtual rig writes the data contract, reproducibly."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from conftest import SMALL, tree_digest

from benchkit.virtual.rig import write_campaign
from benchkit.virtual.truth import get_truth


def test_same_seed_same_files(tmp_path):
    a = write_campaign(SMALL, tmp_path / "a")
    write_campaign(SMALL, tmp_path / "b")
    write_campaign(replace(SMALL, seed=SMALL.seed + 1), tmp_path / "c")
    assert tree_digest(tmp_path / "a") == tree_digest(tmp_path / "b") != tree_digest(tmp_path / "c")
    assert a["n_runs"] == 2 * 2 * 2 * 3 + 2 * 3 + 3 * 3


def test_never_overwrites(tmp_path):
    write_campaign(SMALL, tmp_path / "x")
    with pytest.raises(FileExistsError):
        write_campaign(SMALL, tmp_path / "x")


def test_contract_layout(paper_campaign):
    meta = json.loads((paper_campaign / "campaign.json").read_text())
    for key in ("campaign", "transmission", "final_drive_ratio", "sample_rate_hz", "oil_temp_setpoint_c",
                "oil_temp_tolerance_c"):
        assert key in meta
    idx = pd.read_csv(paper_campaign / "runs.csv")
    assert list(idx.columns) == ["file", "kind", "ratio", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "repeat"]
    assert set(idx["kind"]) == {"cvt", "input_equipment", "output_equipment"}
    cvt = idx[idx["kind"] == "cvt"]
    assert sorted(cvt["ratio"].unique()) == [0.378, 0.7, 1.05, 1.5, 2.631]
    assert sorted(cvt["input_torque_nm"].unique()) == list(range(20, 201, 20))
    assert sorted(cvt["input_speed_rpm"].unique()) == [1000, 1500, 2000, 2500, 3000]
    assert set(cvt["repeat"]) == {1, 2, 3} and len(cvt) == 750
    oe = idx[idx["kind"] == "output_equipment"]
    assert sorted(oe["output_speed_rpm"].unique()) == list(range(200, 1601, 200))
    log = pd.read_csv(paper_campaign / cvt["file"].iloc[0])
    assert list(log.columns) == ["time_s", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "output_torque_nm", "oil_temp_c"]
    assert len(log) == 200 and np.allclose(np.diff(log["time_s"]), 0.05)
    assert log["oil_temp_c"].between(78, 82).all()


def test_paper_truth_looks_like_the_paper():
    # NOTES.md plausibility targets at 2000 r/min: 62..92 %, best at ratios 0.7..1.05 and high torque
    truth = get_truth("paper")
    ratios = np.array([2.631, 1.5, 1.05, 0.7, 0.378])
    torques = np.arange(20.0, 201.0, 20.0)
    eta = truth.efficiency(ratios[:, None], 2000.0, torques[None, :], 80.0)
    assert 0.60 <= eta.min() <= 0.66 and 0.90 <= eta.max() <= 0.93
    best = np.unravel_index(np.argmax(eta), eta.shape)
    assert ratios[best[0]] in (0.7, 1.05) and torques[best[1]] >= 120
    # warmer oil, thinner oil, less drag
    assert truth.efficiency(0.7, 2000.0, 60.0, 100.0) > truth.efficiency(0.7, 2000.0, 60.0, 70.0)


def test_subaru_truth_replays_the_measurement():
    truth = get_truth("subaru")
    df = pd.read_csv(__import__("importlib.resources", fromlist=["files"]).files("benchkit.data")
                     .joinpath("subaru_justy_ecvt_efficiency.csv"))
    row = df[df["measured_point"] == 1].iloc[0]
    got = truth.efficiency(row["cvt_pulley_ratio"], row["input_speed_rpm"], row["input_torque_nm"], 80.0)
    assert float(got) == pytest.approx(row["efficiency"], abs=1e-12)  # a grid node is reproduced exactly


def test_each_torque_sensor_has_one_calibration_error_inside_its_class(tmp_path):
    """The rig realises the accuracy class as one gain error per sensor and campaign (rig docstring):
    recorded in virtual_truth.csv, inside +- class, the same in every run, and applied to every torque
    the sensor logs; the calibration draws leave every other draw of the campaign as it was."""
    a = write_campaign(SMALL, tmp_path / "a")["path"]
    b = write_campaign(replace(SMALL, torque_calibration_error=False), tmp_path / "b")["path"]
    truth = pd.read_csv(f"{a}/virtual_truth.csv")
    limit = SMALL.torque_accuracy_class_pct / 100.0
    for col in ("input_torque_gain_error", "output_torque_gain_error"):
        assert truth[col].nunique() == 1 and 0 < abs(truth[col].iloc[0]) <= limit
    assert (pd.read_csv(f"{b}/virtual_truth.csv")[["input_torque_gain_error", "output_torque_gain_error"]] == 0).all().all()
    g_in, g_out = truth["input_torque_gain_error"].iloc[0], truth["output_torque_gain_error"].iloc[0]
    idx = pd.read_csv(f"{a}/runs.csv")
    for kind, gain in (("cvt", None), ("input_equipment", g_in), ("output_equipment", g_out)):
        f = idx.loc[idx["kind"] == kind, "file"].iloc[0]
        with_cal, without = pd.read_csv(f"{a}/{f}"), pd.read_csv(f"{b}/{f}")
        for col in with_cal.columns:
            if col.endswith("_torque_nm"):
                g = gain if gain is not None else (g_in if col.startswith("input") else g_out)
                # both logs are rounded to 1e-4 N·m: at most 5e-5 N·m each (the gain scales one by < 1.001)
                assert (with_cal[col] - (1 + g) * without[col]).abs().max() <= 1.001e-4, (kind, col)
            else:
                assert with_cal[col].equals(without[col])
