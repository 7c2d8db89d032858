"""Containment: a campaign reads only files inside its folder, writes only inside ``--out``, and two
folders with one campaign id are an error naming both."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
from typer.testing import CliRunner

from benchkit.cli import app

CVT_FILE = "runs/cvt_r1.050_n2000_t160_rep2.csv"
SECRET = "root:x:0:0:root:/root:/bin/bash"


def _reduce(folder, out):
    r = CliRunner().invoke(app, ["reduce", str(folder), "--out", str(out), "--workers", "1", "--json"])
    return r.exit_code, json.loads(r.stdout), r.output


def _relist(campaign, new_name):
    idx = pd.read_csv(campaign / "runs.csv")
    idx.loc[idx["file"] == CVT_FILE, "file"] = new_name
    idx.to_csv(campaign / "runs.csv", index=False)


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink_file", "symlink_passwd"])
def test_run_file_outside_the_campaign_is_refused(small_campaign, tmp_path, how):
    outside = tmp_path / "outside.csv"
    shutil.copy(small_campaign / CVT_FILE, outside)
    (tmp_path / "passwd").write_text(SECRET + "\n")
    name = {"dotdot": "../../outside.csv", "absolute": str(outside), "symlink_file": "runs/link.csv",
            "symlink_passwd": "runs/passwd.csv"}[how]
    if how == "symlink_file":
        (small_campaign / "runs/link.csv").symlink_to(outside)
    if how == "symlink_passwd":
        (small_campaign / "runs/passwd.csv").symlink_to(tmp_path / "passwd")
    _relist(small_campaign, name)
    out = tmp_path / "out"
    code, obj, output = _reduce(small_campaign, out)
    assert code == 0, output  # the rest of the campaign is reduced
    (ex,) = [e for e in obj["campaigns"][0]["excluded"] if e["file"] == name]
    assert "inside" in ex["reason"]
    runs = pd.read_parquet(out / "small" / "runs.parquet").set_index("file")
    assert runs.loc[name, "status"] == "excluded" and runs.loc[name, "sha256"] == ""  # never read
    for text in (output, (out / "small" / "runs.parquet").read_bytes().decode("latin-1")):
        assert "root:x" not in text


def test_symlinked_runs_folder_is_refused(small_campaign, tmp_path):
    shutil.move(small_campaign / "runs", tmp_path / "elsewhere")
    (small_campaign / "runs").symlink_to(tmp_path / "elsewhere")
    code, obj, output = _reduce(small_campaign, tmp_path / "out")
    assert code == 1, output  # every run refused: nothing is written
    c = obj["campaigns"][0]
    assert c["n_used"] == 0 and all("inside" in e["reason"] for e in c["excluded"])
    assert not (tmp_path / "out" / "small").exists()


@pytest.mark.parametrize("cid", ["../../x", "/tmp/abs", "..", ".hidden", "a/b"])
def test_campaign_id_cannot_leave_the_output_root(small_campaign, tmp_path, cid):
    meta = json.loads((small_campaign / "campaign.json").read_text())
    meta["campaign"] = cid
    (small_campaign / "campaign.json").write_text(json.dumps(meta))
    work = tmp_path / "deep" / "er"
    work.mkdir(parents=True)
    out = work / "out"
    code, obj, _ = _reduce(small_campaign, out)
    assert code == 1 and "key 'campaign'" in obj["campaigns"][0]["error"]
    written = [p for p in tmp_path.rglob("*.parquet") if "raw" not in p.parts]
    assert written == []  # nothing written anywhere


def test_two_folders_with_one_campaign_id_name_both(small_master, tmp_path):
    raw = tmp_path / "raw"
    shutil.copytree(small_master, raw / "a")
    shutil.copytree(small_master, raw / "b")  # both say "campaign": "small"
    shutil.copytree(small_master, raw / "c")
    meta = json.loads((raw / "c" / "campaign.json").read_text())
    meta["campaign"] = "other"
    (raw / "c" / "campaign.json").write_text(json.dumps(meta))
    out = tmp_path / "out"
    code, obj, _ = _reduce(raw, out)
    assert code == 1
    by = {c["folder"].rsplit("/", 1)[-1]: c for c in obj["campaigns"]}
    for me, other in (("a", "b"), ("b", "a")):
        err = by[me]["error"]
        assert "'small'" in err and str(raw / other) in err and str(raw / me) in err
    assert by["c"]["error"] is None
    assert not (out / "small").exists() and (out / "other" / "points.parquet").is_file()


def test_empty_raw_root_is_an_error(tmp_path):
    (tmp_path / "raw").mkdir()
    r = CliRunner().invoke(app, ["reduce", str(tmp_path / "raw"), "--out", str(tmp_path / "out"), "--json"])
    assert r.exit_code == 1 and "no campaign folder" in json.loads(r.stdout)["campaigns"][0]["error"]
