"""benchkit sweep: identical results on every backend, resume, recorded failures, the spec."""

from __future__ import annotations

import json
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from benchkit.backends import BackendError, get_backend
from benchkit.backends.local import InProcessBackend
from benchkit.cli import app
from benchkit.io.errors import InputError
from benchkit.sweep.base import build_base
from benchkit.sweep.design import design_variants
from benchkit.sweep.run import run_sweep
from benchkit.sweep.spec import read_spec
from benchkit.sweep.store import ResultStore
from benchkit.sweep.task import ChunkTask, run_chunk

runner = CliRunner()




#: one ECE-15 elementary urban cycle (195 s): idle, three accelerations, TCC lock and unlock;
#: a quarter of UDC, to keep the suite fast
ECE15 = [(0, 0), (11, 0), (15, 15), (23, 15), (28, 0), (49, 0), (54, 15), (61, 32), (85, 32), (96, 0), (117, 0),
         (122, 15), (133, 35), (143, 50), (155, 50), (163, 35), (176, 35), (188, 0), (195, 0)]


def write_spec(folder, processed, body: str, name: str = "t", run: str = "") -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "ece15.csv").write_text("time_s,speed_kmh\n" + "".join(f"{t},{v}\n" for t, v in ECE15))
    text = f'''name = "{name}"
[base]
preset = "paper-car"
processed = "{processed}"
[run]
cycles = ["ece15.csv"]
{run}
[parameters]
{body}
'''
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


#: 2 x 2 x 2 x 2 = 16 variants; ratio_max 0.3 lies below a car's physical range (and below the base
#: ratio_min 0.378), so 8 fail
#: before they run; engine_scale makes two driveline groups (the variogram is regenerated)
BODY = '''final_drive_ratio = [5.0, 6.0]
map_bound = ["lower", "upper"]
ratio_max = [2.631, 0.3]
engine_scale = [1.0, 0.8]
'''


@pytest.fixture(scope="module")
def reference(processed, tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    spec = read_spec(write_spec(d, processed, BODY, run="chunk_size = 3"))
    with InProcessBackend() as be:
        return run_sweep(spec, be, ResultStore(d / "store"))


def test_the_same_sweep_gives_identical_rows_on_every_backend(processed, reference, tmp_path):
    """In-process, 2 processes and a 2-worker LocalCluster, and another chunking: row by row, exactly."""
    pytest.importorskip("distributed")
    ref = reference.table
    assert len(ref) == 16 and reference.tasks == 4  # 2 groups x 4 runnable variants in chunks of 3
    runs = {"processes": ("processes", "chunk_size = 3"), "dask": ("dask", "chunk_size = 3"),
            "processes-auto-chunks": ("processes", "")}
    for label, (name, run) in runs.items():
        spec = read_spec(write_spec(tmp_path / label, processed, BODY, run=run))
        with get_backend(name, workers=2, scheduler="local-cluster" if name == "dask" else None) as be:
            res = run_sweep(spec, be, ResultStore(tmp_path / label / "store"))
        assert res.backend["workers"] == 2
        pd.testing.assert_frame_equal(res.table, ref, check_exact=True, obj=label)


def test_failed_variants_are_recorded_and_the_rest_run(reference):
    t = reference.table
    bad = t[t["ratio_max"] == 0.3]
    assert len(bad) == 8 and (bad["error"] == "ratio_max must be in [0.5, 6] (a car's physical range), got 0.3").all()
    assert bad["l_per_100km"].isna().all()
    good = t[t["ratio_max"] != 0.3]
    assert (good["error"] == "").all() and np.isfinite(good["l_per_100km"]).all()
    assert reference.failed == 8


def test_physics_of_the_swept_rows(reference):
    t = reference.table[reference.table["error"] == ""]
    # more CVT loss (the upper-bound map) never saves fuel, variant for variant
    key = ["final_drive_ratio", "engine_scale", "ratio_max"]
    lo = t[t["map_bound"] == "lower"].set_index(key)
    hi = t[t["map_bound"] == "upper"].set_index(key)
    assert (hi["l_per_100km"] > lo["l_per_100km"]).all()
    assert (hi["cvt_loss_j"] > lo["cvt_loss_j"]).all()
    # the energy audit closes on every row, to the single run's tolerance (test_forward_model)
    assert (t["audit_residual"].abs() < 0.005).all()
    assert (t["cvt_loss_j"] > 0).all() and (t["road_load_work_j"] > 0).all()


class _StopAfter(InProcessBackend):
    """A backend that is 'interrupted' (Ctrl-C) after ``n`` finished tasks."""

    def __init__(self, n: int):
        super().__init__()
        self.n, self.ran = n, 0

    def imap_unordered(self, fn, tasks):
        for out in super().imap_unordered(fn, tasks):
            self.ran += 1
            yield out
            if self.n is not None and self.ran >= self.n:
                raise KeyboardInterrupt


def test_an_interrupted_sweep_resumes_and_gives_the_same_rows(processed, reference, tmp_path):
    spec = read_spec(write_spec(tmp_path, processed, BODY, run="chunk_size = 3"))
    store = ResultStore(tmp_path / "store")
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, _StopAfter(1), store)
    kept = store.load()
    assert len(kept) == 3  # the first task's three variants were stored before the interrupt
    second = _StopAfter(None)
    res = run_sweep(spec, second, store)
    # 5 variants left: 1 of the first group, 4 of the second (in tasks of 3 and 1)
    assert res.reused == 3 and res.computed == 8 - 3 and second.ran == 3
    pd.testing.assert_frame_equal(res.table, reference.table, check_exact=True)
    third = _StopAfter(None)
    again = run_sweep(spec, third, store)
    assert again.computed == 0 and again.reused == 8 and third.ran == 0


def test_one_failing_variant_in_a_batch_fails_alone(processed, reference, tmp_path):
    spec = read_spec(write_spec(tmp_path, processed, BODY))
    base = build_base(spec)
    from benchkit.sim.cycles import read_cycle_csv

    ok = reference.table[(reference.table["error"] == "") & (reference.table["engine_scale"] == 1.0)].iloc[0]
    from benchkit.sim.batch import BATCH_PARAMETERS

    good = (ok["variant_key"], {k: ok[k] for k in BATCH_PARAMETERS})
    # bypass the pre-flight check: the batch itself raises, then each variant runs alone
    bad = ("k-bad", {**good[1], "ratio_min": 2.0, "ratio_max": 1.0})
    rows = run_chunk(ChunkTask(base, 1.0, None, read_cycle_csv(tmp_path / "ece15.csv"), "driver", 0.1, (good, bad)))
    assert rows[1]["error"] == "ValueError: variant 0: ratio_min 2 must be below ratio_max 1"
    assert rows[0]["error"] == "" and rows[0]["l_per_100km"] == ok["l_per_100km"]


def test_spec_errors_name_the_file_and_key(processed, tmp_path):
    cases = {
        "unknown": ('gear_count = [5, 6]', "unknown parameter 'gear_count'"),
        "range": ('mass_kg = { min = 1500, max = 1900 }', "a range in a grid design needs num"),
        "both": ('map_bound = ["lower"]\nloss_blend = [0.5]', "not both"),
        "names": ('map_bound = [1, 2]', "takes names"),
        "order": ('mass_kg = { min = 1900, max = 1500, num = 3 }', "below min"),
    }
    for name, (body, msg) in cases.items():
        with pytest.raises(InputError) as e:
            read_spec(write_spec(tmp_path, processed, body, name=name))
        assert msg in str(e.value) and f"{name}.toml" in str(e.value), str(e.value)
    bad = tmp_path / "broken.toml"
    bad.write_text("name = \n")
    with pytest.raises(InputError, match="broken.toml: not valid TOML"):
        read_spec(bad)
    with pytest.raises(InputError, match="no such sweep spec file"):
        read_spec(tmp_path / "missing.toml")


def test_a_latin_hypercube_design_is_seeded_and_in_range(processed, tmp_path):
    body = 'mass_kg = { min = 1500, max = 1900 }\nfinal_drive_ratio = { min = 4.5, max = 6.5 }\nmap_bound = ["lower", "mean", "upper"]'
    p = write_spec(tmp_path, processed, body)
    p.write_text(p.read_text() + '\n[design]\nkind = "lhs"\nsamples = 30\nseed = 7\n')
    spec = read_spec(p)
    a, b = design_variants(spec), design_variants(spec)
    assert a == b and len(a) == 30
    m = np.array([v["mass_kg"] for v in a])
    assert m.min() >= 1500 and m.max() <= 1900
    # Latin hypercube: exactly one sample in each of 30 equal strata of every range
    assert sorted(np.floor((m - 1500) / 400 * 30).astype(int)) == list(range(30))
    assert {v["map_bound"] for v in a} == {"lower", "mean", "upper"}


def test_dask_is_optional(monkeypatch, processed, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    with pytest.raises(BackendError, match=r"pip install 'benchkit\[dask\]'"):
        get_backend("dask")
    spec = write_spec(tmp_path, processed, 'final_drive_ratio = [5.6]')
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler", "local-cluster"])
    assert r.exit_code == 1 and "benchkit[dask]" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--backend", "inprocess", "--no-plots"])
    assert r.exit_code == 0, r.output


def test_the_command_writes_its_outputs_and_reuses_them(processed, tmp_path):
    spec = write_spec(tmp_path, processed, 'final_drive_ratio = [5.0, 6.0]\nmass_kg = [1600, 1800]')
    out = tmp_path / "out"
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--backend", "inprocess", "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads(r.stdout)
    assert m["rows"] == 4 and m["computed"] == 4 and m["failed"] == 0
    for f in ("results.parquet", "summary.csv", "best.csv", "sweep.json", "plots/fuel_vs_parameters.png",
              "plots/best_variants.png"):
        assert (out / f).is_file(), f
    summary = pd.read_csv(out / "summary.csv")
    heavy = summary[(summary["parameter"] == "mass_kg") & (summary["value"] == 1800.0)]["l_per_100km_mean"].item()
    light = summary[(summary["parameter"] == "mass_kg") & (summary["value"] == 1600.0)]["l_per_100km_mean"].item()
    assert heavy > light  # 200 kg more: more fuel on the urban cycle
    first = pd.read_parquet(out / "results.parquet")
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--backend", "processes", "--json", "--no-plots"])
    m2 = json.loads(r.stdout)
    assert m2["computed"] == 0 and m2["reused"] == 4
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), first, check_exact=True)
    # one more mass: only its two rows are computed (on two processes), the four others reused
    spec.write_text(spec.read_text().replace("mass_kg = [1600, 1800]", "mass_kg = [1600, 1800, 2000]"))
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "2", "--json", "--no-plots"])
    m3 = json.loads(r.stdout)
    assert m3["computed"] == 2 and m3["reused"] == 4 and m3["backend"] == {"backend": "processes", "workers": 2}
    third = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(third[third["mass_kg"] != 2000].reset_index(drop=True),
                                  first.drop(columns="variant_id").assign(variant_id=[0, 1, 3, 4])[third.columns],
                                  check_exact=True)


def test_the_bundled_example_spec_runs(processed, tmp_path):
    """The README's example, run end to end on the sample map (its processed/ path redirected)."""
    from pathlib import Path

    src = Path(__file__).parents[2] / "examples" / "sweep-final-drive.toml"
    spec = read_spec(src)
    assert len(design_variants(spec)) == 45  # as its comment says: 5 x 3 x 3
    assert spec.resolve(spec.base.processed).name == "processed"
    copy = tmp_path / src.name
    copy.write_text(src.read_text().replace('processed = "../processed"', f'processed = "{processed}"'))
    r = runner.invoke(app, ["sweep", str(copy), "--out", str(tmp_path / "out"), "--backend", "inprocess", "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads(r.stdout)
    assert m["rows"] == 45 and m["failed"] == 0
    t = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert (t["seconds_outside_tolerance"] <= 5).all()  # every variant of the paper car drives NEDC
    # the lower-bound map never costs more fuel than the upper, variant for variant
    key = ["final_drive_ratio", "mass_kg"]
    lo = t[t["map_bound"] == "lower"].set_index(key)["l_per_100km"]
    hi = t[t["map_bound"] == "upper"].set_index(key)["l_per_100km"]
    assert (lo < hi).all()


def _keys(spec_path):
    from benchkit.sweep.run import plan

    spec = read_spec(spec_path)
    return list(plan(spec, build_base(spec))["variant_key"])


def test_a_changed_input_gets_new_keys_and_an_unchanged_one_keeps_them(processed, tmp_path):
    body = 'mass_kg = [1600, 1800]'
    k0 = _keys(write_spec(tmp_path / "a", processed, body))
    assert k0 == _keys(write_spec(tmp_path / "b", processed, body))  # same content, other folder: same keys
    assert len(set(k0)) == 2
    assert set(k0).isdisjoint(_keys(write_spec(tmp_path / "c", processed, body, run="dt_s = 0.05")))
    assert set(k0).isdisjoint(_keys(write_spec(tmp_path / "d", processed, body, run='mode = "cruise"')))
    p = write_spec(tmp_path / "e", processed, body)
    (tmp_path / "e" / "ece15.csv").write_text("time_s,speed_kmh\n0,0\n20,30\n40,30\n50,0\n60,0\n")
    assert set(k0).isdisjoint(_keys(p))  # another cycle under the same name
    p = write_spec(tmp_path / "f", processed, body)
    p.write_text(p.read_text().replace('preset = "paper-car"', 'preset = "paper-car"\nmethod = "interpolated"'))
    assert set(k0).isdisjoint(_keys(p))  # another lookup method


def test_a_new_map_version_gets_new_keys_and_is_recomputed(processed, tmp_path):
    """The store key holds the map's content hash: the same spec against a map of other content
    (here the same campaign rebuilt on the set-torque axis, a new latest version) recomputes every
    variant; against an unchanged map it reuses them."""
    import shutil

    from benchkit.maps.build import BuildSettings
    from benchkit.maps.stage import build_campaign

    root = tmp_path / "processed"
    shutil.copytree(processed, root)  # the session's processed/ stays as it is
    spec_path = write_spec(tmp_path / "spec", root, "mass_kg = [1600, 1800]")
    store = ResultStore(tmp_path / "store")
    with InProcessBackend() as be:
        first = run_sweep(read_spec(spec_path), be, store)
    assert first.computed == 2 and first.failed == 0
    campaign = first.map_info["campaign"]
    rebuilt = build_campaign(root, campaign, settings=BuildSettings(torque_axis="set"))
    assert rebuilt.written and rebuilt.content_sha256 != first.map_info["content_sha256"]
    with InProcessBackend() as be:
        second = run_sweep(read_spec(spec_path), be, store)
    assert second.map_info["version"] == rebuilt.version != first.map_info["version"]
    old, new = set(first.table["variant_key"]), set(second.table["variant_key"])
    assert old.isdisjoint(new), "a map of other content must give the variants other store keys"
    assert second.reused == 0 and second.computed == 2, (
        f"reused {second.reused}, computed {second.computed}: results of the old map were reused")
    # the new map's losses reach the results (the set axis puts each loss 1..3 N·m higher in torque)
    assert (second.table["cvt_loss_j"] != first.table["cvt_loss_j"]).all()
    with InProcessBackend() as be:
        third = run_sweep(read_spec(spec_path), be, store)
    assert third.reused == 2 and third.computed == 0  # unchanged map: stored rows reused


def test_swept_schedules_by_content_blends_and_effective_columns(processed, tmp_path):
    from benchkit.sweep.task import _GROUP_CACHE

    spec_path = write_spec(tmp_path, processed, 'schedule = ["optimal", "flat.csv"]\nloss_blend = [-0.5, 0.5]')
    rows = "".join(f"{v},{t},{n}\n" for v in (0, 50, 200) for t, n in ((0, 1400), (100, 2600)))
    (tmp_path / "flat.csv").write_text("vehicle_speed_kmh,throttle_pct,input_speed_rpm\n" + rows)
    spec = read_spec(spec_path)
    with InProcessBackend() as be:
        res = run_sweep(spec, be, ResultStore(tmp_path / "store"))
    t = res.table
    assert (t["error"] == "").all() and len(t) == 4
    assert list(t["schedule"]) == ["optimal", "optimal", "flat.csv", "flat.csv"]
    assert list(t["loss_blend"]) == [-0.5, 0.5, -0.5, 0.5] and (t["map_bound"] == "").all()
    assert (t["mass_kg"] == 1681.0).all() and (t["final_drive_ratio"] == 5.6).all()  # the base car's
    assert t.loc[1, "cvt_loss_j"] > t.loc[0, "cvt_loss_j"]  # further towards the upper map
    assert t.loc[2, "l_per_100km"] != t.loc[0, "l_per_100km"]  # the table schedule drives differently
    # the CSV edited, in the same process: new keys, and the new table is used, not a cached one
    assert _GROUP_CACHE
    (tmp_path / "flat.csv").write_text("vehicle_speed_kmh,throttle_pct,input_speed_rpm\n" + rows.replace(",2600", ",3400"))
    with InProcessBackend() as be:
        again = run_sweep(read_spec(spec_path), be, ResultStore(tmp_path / "store"))
    assert again.reused == 2 and again.computed == 2  # the optimal-schedule rows are reused
    assert again.table.loc[2, "variant_key"] != t.loc[2, "variant_key"]
    assert again.table.loc[2, "l_per_100km"] != t.loc[2, "l_per_100km"]


def test_unknown_cycle_or_mode_is_a_spec_error(processed, tmp_path):
    with pytest.raises(InputError, match="unknown"):
        read_spec(write_spec(tmp_path, processed, "mass_kg = [1600]", run='mode = "robot"'))
    p = write_spec(tmp_path, processed, "mass_kg = [1600]", name="c")
    p.write_text(p.read_text().replace('cycles = ["ece15.csv"]', 'cycles = ["nedc2"]'))
    with pytest.raises(InputError, match="c.toml"):
        read_spec(p)


def _die(x):
    import os

    if x == 1:
        os._exit(3)  # a worker lost (killed, out of memory)
    return x


def test_a_dead_worker_fails_its_pending_tasks_and_the_pool_recovers():
    from benchkit.backends.local import ProcessBackend

    with ProcessBackend(workers=2) as be:
        out = list(be.imap_unordered(_die, [0, 1, 2, 3]))
        assert any("worker process died" in o.error for o in out) and len(out) == 4
        again = sorted((o.index, o.result) for o in be.imap_unordered(_die, [0, 2, 4]))
        assert again == [(0, 0), (1, 2), (2, 4)]


def test_progress_reaches_the_total_when_the_design_repeats_a_variant(processed, tmp_path):
    spec = read_spec(write_spec(tmp_path, processed, "mass_kg = [1600, 1600, 1700]"))
    seen = []
    with InProcessBackend() as be:
        res = run_sweep(spec, be, ResultStore(tmp_path / "store"), on_progress=lambda d, t: seen.append((d, t)))
    assert res.computed == 2 and len(res.table) == 3  # the repeated variant ran once, is reported twice
    assert res.table.loc[0, "l_per_100km"] == res.table.loc[1, "l_per_100km"]
    assert seen[0] == (0, 3) and seen[-1] == (3, 3)


def test_a_vehicle_json_base_and_its_files_in_the_key(processed, tmp_path):
    from benchkit.sim.presets import write_paper_car

    write_paper_car(tmp_path / "car")
    body = "final_drive_ratio = [5.0, 6.0]"
    p = write_spec(tmp_path, processed, body)
    p.write_text(p.read_text().replace('preset = "paper-car"', 'vehicle = "car/vehicle.json"'))
    spec = read_spec(p)
    with InProcessBackend() as be:
        res = run_sweep(spec, be, ResultStore(tmp_path / "store"))
    assert (res.table["error"] == "").all() and (res.table["mass_kg"] == 1681.0).all()
    # the same car as the preset gives the preset's numbers, to the 6 significant digits that
    # write_paper_car gives the engine CSVs
    q = write_spec(tmp_path / "preset", processed, body)
    with InProcessBackend() as be:
        ref = run_sweep(read_spec(q), be, ResultStore(tmp_path / "preset" / "store"))
    np.testing.assert_allclose(res.table["l_per_100km"], ref.table["l_per_100km"], rtol=1e-5)
    k0 = _keys(p)
    fm = tmp_path / "car" / "engine_fuel_map.csv"
    fm.write_text(fm.read_text().replace("\n500,", "\n500.0,", 1))  # same numbers, other bytes
    assert set(k0).isdisjoint(_keys(p))  # a changed car file: new keys (content, conservatively by bytes)
