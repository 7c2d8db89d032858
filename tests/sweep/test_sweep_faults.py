"""A sweep never reuses or writes a wrong number: corrupted store files are refused by their page
checksums, non-finite results fail their variant with the column named, non-finite spec values
are refused with their key."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from benchkit.cli import app
from benchkit.io.errors import InputError
from benchkit.sweep.spec import read_spec

runner = CliRunner()

#: a 50 s urban trace (idle, 30 km/h, stop): enough to give every result column a value, short
#: enough for a few sweeps per test
TRACE = [(0, 0), (5, 0), (15, 30), (35, 30), (45, 0), (50, 0)]


def write_spec(folder, processed, body: str, name: str = "f") -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "trace.csv").write_text("time_s,speed_kmh\n" + "".join(f"{t},{v}\n" for t, v in TRACE))
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\n[base]\npreset = "paper-car"\nprocessed = "{processed}"\n'
                    f'[run]\ncycles = ["trace.csv"]\n[parameters]\n{body}\n')
    return path


def sweep(spec, out, *extra):
    return runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--backend", "inprocess", "--no-plots", *extra])


def _silent_flip(path, column):
    """A copy of ``path``'s bytes with one bit of ``column``'s data page flipped such that a reader
    that does not verify checksums still decodes it, to other numbers (None if no byte does)."""
    good = path.read_bytes()
    want = pq.read_table(pa.BufferReader(good)).column(column).to_numpy()
    md = pq.ParquetFile(pa.BufferReader(good)).metadata
    names = [md.schema.column(i).name for i in range(md.num_columns)]
    col = md.row_group(0).column(names.index(column))
    for off in range(col.data_page_offset, col.data_page_offset + col.total_compressed_size):
        data = bytearray(good)
        data[off] ^= 0x01
        try:
            got = pq.read_table(pa.BufferReader(bytes(data))).column(column).to_numpy()
        except (OSError, pa.ArrowException):
            continue
        if np.isfinite(got).all() and not (got == want).all():
            return bytes(data), got
    return None, None


def test_a_corrupted_store_file_is_refused_by_name_never_reused(processed, tmp_path):
    spec = write_spec(tmp_path, processed, "mass_kg = [1500, 1600, 1700, 1800]")
    out = tmp_path / "out"
    r = sweep(spec, out)
    assert r.exit_code == 0, r.output
    first = pd.read_parquet(out / "results.parquet")
    (chunk,) = (out / "store").glob("chunk-*.parquet")
    data, wrong = _silent_flip(chunk, "l_per_100km")
    assert data is not None, "no flip of the page decodes silently: the test would not show the bug"
    chunk.write_bytes(data)
    # without verification these are finite, wrong fuel figures that a re-run would reuse
    assert not np.allclose(wrong, first["l_per_100km"].to_numpy(), rtol=0, atol=0)
    r = sweep(spec, out)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert chunk.name in r.output and "CRC" in r.output, r.output
    assert "delete this file and run the same command again" in r.output
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), first)  # the good outputs kept
    chunk.unlink()  # as the message says: the variants are computed again, to the same numbers
    r = sweep(spec, out, "--json")
    assert r.exit_code == 0, r.output
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), first, check_exact=True)


def test_a_store_file_holding_a_non_finite_row_is_refused(processed, tmp_path):
    from benchkit.io.atomic import atomic_write_parquet

    spec = write_spec(tmp_path, processed, "mass_kg = [1500, 1600]")
    out = tmp_path / "out"
    assert sweep(spec, out).exit_code == 0
    (chunk,) = (out / "store").glob("chunk-*.parquet")
    rows = pd.read_parquet(chunk)
    rows.loc[1, "cvt_loss_j"] = np.nan  # written with valid checksums, by another tool or an old bug
    atomic_write_parquet(chunk, rows)
    r = sweep(spec, out)
    assert r.exit_code == 1 and chunk.name in r.output and "non-finite cvt_loss_j" in r.output, r.output


def _poison(monkeypatch, edits):
    """Make the simulator give, for the variant of each mass [kg] in ``edits``, the values given."""
    import benchkit.sweep.task as task

    real = task.simulate_batch

    def fake(*a, **kw):
        frame = real(*a, **kw)
        for mass, values in edits.items():
            for col, v in values.items():
                frame.loc[frame["mass_kg"] == mass, col] = v
        return frame

    monkeypatch.setattr(task, "simulate_batch", fake)


def test_a_non_finite_result_fails_its_variant_naming_the_column(processed, tmp_path, monkeypatch):
    # 1600 kg: a NaN in the energy audit with finite fuel; 1700 kg: no distance, so inf L/100 km
    _poison(monkeypatch, {1600.0: {"cvt_loss_j": np.nan}, 1700.0: {"distance_km": 0.0, "l_per_100km": np.inf}})
    spec = write_spec(tmp_path, processed, "mass_kg = [1500, 1600, 1700]")
    out = tmp_path / "out"
    r = sweep(spec, out)
    assert r.exit_code == 0 and "Traceback" not in r.output, r.output
    t = pd.read_parquet(out / "results.parquet").set_index("mass_kg")
    assert t.loc[1500.0, "error"] == "" and np.isfinite(t.loc[1500.0, "cvt_loss_j"])
    assert t.loc[1600.0, "error"] == "the simulation gave a non-finite cvt_loss_j (nan)"
    assert t.loc[1700.0, "error"] == "the simulation gave a non-finite l_per_100km (inf)"
    assert np.isnan(t.loc[1700.0, "l_per_100km"])  # a failed row holds NaN ("no value"), never inf
    assert "variant 1 on trace failed: the simulation gave a non-finite cvt_loss_j" in r.output
    best = pd.read_csv(out / "best.csv")
    assert list(best["mass_kg"]) == [1500.0]  # neither failed variant is ranked
    stored = pd.concat(pd.read_parquet(f) for f in (out / "store").glob("chunk-*.parquet"))
    assert list(stored["variant_key"]) == [t.loc[1500.0, "variant_key"]]  # nor stored: a re-run tries them again


def test_a_non_finite_value_in_a_row_without_error_is_never_written(processed, tmp_path, monkeypatch):
    """The table's own guard, behind the task's: with the task's check gone (the bug it guards
    against), the sweep refuses its table, naming the variant, its values and the column."""
    import benchkit.sweep.task as task

    _poison(monkeypatch, {1600.0: {"rms_deviation_kmh": np.nan}})
    monkeypatch.setattr(task, "simulation_problems", lambda frame: [""] * len(frame))
    spec = write_spec(tmp_path, processed, "mass_kg = [1500, 1600]")
    out = tmp_path / "out"
    r = sweep(spec, out)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "variant 1 on trace (mass_kg=1600.0) has no error but a non-finite rms_deviation_kmh (nan)" in r.output
    assert not (out / "results.parquet").exists()
    stored = pd.concat(pd.read_parquet(f) for f in (out / "store").glob("chunk-*.parquet"))
    assert len(stored) == 1 and np.isfinite(stored["rms_deviation_kmh"]).all()  # the store keeps results only


@pytest.mark.parametrize("body, key", [("mass_kg = [1600, inf]", "mass_kg: inf is not a finite number"),
                                       ("road_load_scale = [nan]", "road_load_scale: nan is not a finite number"),
                                       ("final_drive_ratio = { min = 4.0, max = inf, num = 3 }",
                                        "max inf is not a finite number")])
def test_a_non_finite_spec_value_is_refused_with_its_key(processed, tmp_path, body, key):
    spec = write_spec(tmp_path, processed, body)
    with pytest.raises(InputError) as e:
        read_spec(spec)
    assert "f.toml" in str(e.value) and key in str(e.value)
    r = sweep(spec, tmp_path / "out")
    assert r.exit_code == 1 and "Traceback" not in r.output and key in r.output
    assert not (tmp_path / "out").exists()


def test_an_unwritable_output_or_store_folder_is_a_message_not_a_traceback(processed, tmp_path, monkeypatch):
    import errno
    import os

    import benchkit.sweep.store as store
    import benchkit.sweep.write as write

    def refuse(code):
        def f(*a, **kw):
            raise OSError(code, os.strerror(code))

        return f

    spec = write_spec(tmp_path, processed, "mass_kg = [1500]")
    out = tmp_path / "out"
    with monkeypatch.context() as m:
        m.setattr(write, "atomic_write_parquet", refuse(errno.EROFS))
        r = sweep(spec, out)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "the file system is read-only" in r.output and "run the same command again" in r.output
    with monkeypatch.context() as m:
        m.setattr(store, "atomic_write_parquet", refuse(errno.ENOSPC))
        r = sweep(spec, tmp_path / "out2")
    assert r.exit_code == 1 and "Traceback" not in r.output and "the disk is full" in r.output, r.output
    r = sweep(spec, out, "--json")  # the store kept the variant the first run computed
    assert r.exit_code == 0 and '"reused": 1' in r.stdout, r.output


def test_a_car_outside_its_physical_range_is_a_failed_design_not_a_result(processed, tmp_path):
    """A 1e300 kg car ran as a "valid" row of ~5e300 L/100 km: the swept car attributes are held to
    the car builder's physical ranges (``benchkit.sim.car.RANGES``), and such a variant fails with
    its reason while the others run."""
    spec = write_spec(tmp_path, processed, "mass_kg = [1500, 1e300]\nfinal_drive_ratio = [5.6, 40.0]")
    out = tmp_path / "out"
    r = sweep(spec, out)
    assert r.exit_code == 0 and "Traceback" not in r.output, r.output
    t = pd.read_parquet(out / "results.parquet")
    ok = t[(t["mass_kg"] == 1500.0) & (t["final_drive_ratio"] == 5.6)]
    assert len(ok) == 1 and ok["error"].iloc[0] == "" and np.isfinite(ok["l_per_100km"].iloc[0])
    bad = t.drop(ok.index)
    assert len(bad) == 3 and bad["l_per_100km"].isna().all()
    assert (bad.loc[bad["mass_kg"] > 1e299, "error"] == "mass_kg must be in [300, 5000] (a car's physical range), got 1e+300").all()
    assert bad.loc[(bad["mass_kg"] == 1500.0), "error"].iloc[0] == (
        "final_drive_ratio must be in [1, 10] (a car's physical range), got 40")
