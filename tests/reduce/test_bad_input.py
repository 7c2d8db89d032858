"""Each kind of bad input gives a clear message naming the file and the problem, and the rest
of the campaign is still reduced. Raw files are never modified."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import tree_digest

CVT_FILE = "runs/cvt_r1.050_n2000_t160_rep2.csv"
POINT = "r1.050_n2000_t160"


def _excluded(res, file):
    reasons = [e["reason"] for e in res.excluded if e["file"] == file]
    assert reasons, f"{file} not excluded; excluded: {res.excluded}"
    return reasons[0]


def _rest_reduced(res, n_points=8, flagged_point=POINT):
    """All 8 points of the small campaign are there; the damaged one lost a repeat."""
    assert res.error is None
    points = pd.read_parquet(f"{res.out_dir}/points.parquet")
    assert len(points) == n_points
    row = points.set_index("point_id").loc[flagged_point]
    assert row["n_repeats"] == 2 and "missing_repeat" in row["flags"].split(",")
    others = points[points["point_id"] != flagged_point]
    assert (others["n_repeats"] == 3).all()
    return points


def _edit_csv(path, fn):
    df = pd.read_csv(path)
    out = fn(df)
    (df if out is None else out).to_csv(path, index=False)


def test_clean_small_campaign(small_campaign, reduce_one):
    res = reduce_one(small_campaign)
    assert res.error is None and res.n_excluded == 0 and res.n_points == 8


def test_missing_channel(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.drop(columns="oil_temp_c"))
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert "oil_temp_c" in reason and "missing" in reason
    _rest_reduced(res)


def test_wrong_units_in_column_name(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.rename(columns={"input_torque_nm": "input_torque_lbft"}))
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert "input_torque_lbft" in reason and "wrong unit" in reason and "N·m" in reason
    _rest_reduced(res)


def test_wrong_column_name(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.rename(columns={"time_s": "t"}))
    reason = _excluded(reduce_one(small_campaign), CVT_FILE)
    assert "time_s" in reason and "missing" in reason


def test_truncated_file_at_a_line(small_campaign, reduce_one):
    p = small_campaign / CVT_FILE
    lines = p.read_text().splitlines(keepends=True)
    p.write_text("".join(lines[: len(lines) // 2]))
    res = reduce_one(small_campaign)
    assert "truncated" in _excluded(res, CVT_FILE)
    _rest_reduced(res)


def test_truncated_file_mid_line(small_campaign, reduce_one):
    p = small_campaign / CVT_FILE
    text = p.read_text()
    p.write_text(text[: len(text) // 2 + 7])  # cut inside a row
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert "unreadable CSV" in reason or "truncated" in reason
    _rest_reduced(res)


def test_long_nan_gap_excludes(small_campaign, reduce_one):
    def nan(df):
        df.loc[100:120, "output_torque_nm"] = np.nan

    _edit_csv(small_campaign / CVT_FILE, nan)
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert "NaN" in reason and "output_torque_nm" in reason and "row 101" in reason
    _rest_reduced(res)


def test_short_nan_gap_is_bridged_and_flagged(small_campaign, reduce_one):
    def nan(df):
        df.loc[100:101, "input_speed_rpm"] = np.nan

    _edit_csv(small_campaign / CVT_FILE, nan)
    res = reduce_one(small_campaign)
    assert res.n_excluded == 0
    runs = pd.read_parquet(f"{res.out_dir}/runs.parquet").set_index("file")
    assert "nan_gap:2" in runs.loc[CVT_FILE, "flags"]


def test_non_numeric_value(small_campaign, reduce_one):
    p = small_campaign / CVT_FILE
    lines = p.read_text().splitlines()
    cells = lines[50].split(",")
    cells[2] = "12,5".replace(",", ";")
    lines[50] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    reason = _excluded(reduce_one(small_campaign), CVT_FILE)
    assert "non-numeric" in reason and "12;5" in reason and "input_torque_nm" in reason


def test_time_not_monotonic(small_campaign, reduce_one):
    def swap(df):
        df.loc[[40, 41], "time_s"] = df.loc[[41, 40], "time_s"].to_numpy()

    _edit_csv(small_campaign / CVT_FILE, swap)
    reason = _excluded(reduce_one(small_campaign), CVT_FILE)
    assert "time_s is not strictly increasing" in reason


def test_wrong_sample_rate(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.__setitem__("time_s", df["time_s"] * 2))
    reason = _excluded(reduce_one(small_campaign), CVT_FILE)
    assert "sample interval" in reason and "20 Hz" in reason


def test_duplicated_repeat(small_campaign, reduce_one):
    idx = pd.read_csv(small_campaign / "runs.csv")
    dup = idx[idx["file"] == CVT_FILE].copy()
    src = small_campaign / CVT_FILE
    (small_campaign / "runs/extra.csv").write_bytes(src.read_bytes())
    dup["file"] = "runs/extra.csv"
    pd.concat([idx, dup]).to_csv(small_campaign / "runs.csv", index=False)
    res = reduce_one(small_campaign)
    assert "duplicate repeat 2" in _excluded(res, "runs/extra.csv")
    points = pd.read_parquet(f"{res.out_dir}/points.parquet")
    assert (points["n_repeats"] == 3).all()


def test_missing_repeat(small_campaign, reduce_one):
    idx = pd.read_csv(small_campaign / "runs.csv")
    idx[idx["file"] != CVT_FILE].to_csv(small_campaign / "runs.csv", index=False)
    res = reduce_one(small_campaign)
    _rest_reduced(res)
    assert any("not listed in runs.csv" in w and CVT_FILE in w for w in res.warnings)


def test_oil_out_of_tolerance_excludes(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.__setitem__("oil_temp_c", df["oil_temp_c"] + 5.0))
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert "oil temperature out of tolerance" in reason and "80 ± 2" in reason
    _rest_reduced(res)


def test_oil_excursion_is_flagged(small_campaign, reduce_one):
    def spike(df):
        df.loc[150:155, "oil_temp_c"] = 82.6

    _edit_csv(small_campaign / CVT_FILE, spike)
    res = reduce_one(small_campaign)
    assert res.n_excluded == 0
    points = pd.read_parquet(f"{res.out_dir}/points.parquet").set_index("point_id")
    assert "oil_out_of_tolerance" in points.loc[POINT, "flags"]


def test_unreadable_file(small_campaign, reduce_one):
    (small_campaign / CVT_FILE).write_bytes(bytes(range(256)) * 20)
    res = reduce_one(small_campaign)
    assert "unreadable" in _excluded(res, CVT_FILE) or "non-numeric" in _excluded(res, CVT_FILE)
    _rest_reduced(res)


def test_listed_file_missing(small_campaign, reduce_one):
    (small_campaign / CVT_FILE).unlink()
    res = reduce_one(small_campaign)
    assert "file not found" in _excluded(res, CVT_FILE)
    _rest_reduced(res)


def test_bad_runs_csv_row(small_campaign, reduce_one):
    idx = pd.read_csv(small_campaign / "runs.csv")
    k = int(np.flatnonzero(idx["file"] == CVT_FILE)[0])
    idx.loc[k, "kind"] = "cvtt"
    idx.to_csv(small_campaign / "runs.csv", index=False)
    res = reduce_one(small_campaign)
    reason = _excluded(res, CVT_FILE)
    assert f"runs.csv row {k + 1}" in reason and "cvtt" in reason
    _rest_reduced(res)


def test_runs_csv_with_a_column_named_twice(small_campaign, reduce_one):
    path = small_campaign / "runs.csv"
    lines = path.read_text().splitlines()
    lines[0] += ", ratio"  # " ratio" is read as "ratio": two columns would claim the set ratio
    path.write_text("\n".join([lines[0]] + [ln + ",2.0" for ln in lines[1:]]) + "\n")
    res = reduce_one(small_campaign)
    assert res.error is not None and "runs.csv" in res.error and "'ratio' twice" in res.error


def test_missing_campaign_json(tmp_path, small_master, reduce_one):
    import shutil

    from benchkit.reduce.campaign import ReduceSettings, reduce_tree

    root = tmp_path / "raw"
    shutil.copytree(small_master, root / "good")
    shutil.copytree(small_master, root / "bad")
    (root / "bad" / "campaign.json").unlink()
    # the good campaign's id is in its campaign.json ("small"); give it a distinct one
    meta = json.loads((root / "good" / "campaign.json").read_text())
    meta["campaign"] = "good"
    (root / "good" / "campaign.json").write_text(json.dumps(meta))
    results = {r.folder.split("/")[-1]: r for r in reduce_tree(root, tmp_path / "out", ReduceSettings(workers=1))}
    assert "campaign.json is missing" in results["bad"].error and "bad/campaign.json" in results["bad"].error
    assert results["good"].error is None and results["good"].n_points == 8


def test_campaign_json_bad_key(small_campaign, reduce_one):
    meta = json.loads((small_campaign / "campaign.json").read_text())
    del meta["final_drive_ratio"]
    meta["sample_rate_hz"] = "fast"
    (small_campaign / "campaign.json").write_text(json.dumps(meta))
    res = reduce_one(small_campaign)
    assert "final_drive_ratio" in res.error and "sample_rate_hz" in res.error


def test_raw_files_never_modified(small_campaign, reduce_one):
    _edit_csv(small_campaign / CVT_FILE, lambda df: df.drop(columns="oil_temp_c"))
    before = tree_digest(small_campaign)
    reduce_one(small_campaign)
    assert tree_digest(small_campaign) == before


@pytest.mark.parametrize("fmt", ["parquet"])
def test_parquet_logs(tmp_path, fmt, reduce_one):
    from dataclasses import replace

    from conftest import SMALL

    from benchkit.virtual.rig import write_campaign

    folder = tmp_path / "pq"
    write_campaign(replace(SMALL, file_format=fmt), folder)
    res = reduce_one(folder)
    assert res.error is None and res.n_points == 8 and res.n_excluded == 0
