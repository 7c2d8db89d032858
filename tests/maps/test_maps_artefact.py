"""Artefact versions: contents, reproducible hash, never overwritten, atomic, latest."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchkit import __version__
from benchkit.io.errors import InputError
from benchkit.maps import artefact as art_mod
from benchkit.maps.artefact import (
    list_versions,
    maps_dir,
    read_artefact,
    resolve_version,
)
from benchkit.maps.build import BuildSettings
from benchkit.maps.stage import build_campaign, select_campaigns

from .synthetic import CAMPAIGN, reduction_meta, synthetic_points, write_processed


def _tree_bytes(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_first_build_writes_a_self_describing_version(processed_root, mapset):
    res = build_campaign(processed_root, CAMPAIGN)
    assert res.written and res.version == "v0001" and res.n_cells == 250 and res.n_filled == 0
    art = read_artefact(maps_dir(processed_root, CAMPAIGN))
    m = art.manifest
    assert m["campaign"] == CAMPAIGN and m["schema_version"] == "1.0"
    assert m["benchkit_version"] == __version__ and m["created_utc"].endswith("+00:00")
    assert m["inputs"]["raw_sha256"] == "a" * 64 and m["inputs"]["settings_sha256"] == "b" * 64
    assert m["bound_curves"]["curves"]["high"] == {"a": 2.8035, "b": 7e-5}
    assert m["lookup_grid"]["band_edges_rpm"] == [1250.0, 1750.0, 2250.0, 2750.0]
    assert m["lookup_grid"]["methods"] == ["interpolated", "piecewise"]
    assert len(m["lookup_grid"]["extrapolation"]) == 5
    assert m["content_sha256"] == res.content_sha256
    for name in ("loss_nm", "loss_lower_nm", "loss_upper_nm", "loss_u95_nm", "n_repeats"):
        assert np.array_equal(getattr(art.maps, name), getattr(mapset, name))
    assert (art.maps.flags == mapset.flags).all()


def test_same_inputs_same_hash_unchanged_build_writes_nothing(tmp_path, processed_root):
    first = build_campaign(processed_root, CAMPAIGN)
    again = build_campaign(processed_root, CAMPAIGN)
    assert not again.written and again.version == "v0001" and again.content_sha256 == first.content_sha256
    assert list_versions(maps_dir(processed_root, CAMPAIGN)) == ["v0001"]
    other = tmp_path / "elsewhere"  # an independent build from the same inputs, later
    write_processed(other, synthetic_points(), reduction_meta())
    assert build_campaign(other, CAMPAIGN).content_sha256 == first.content_sha256


def test_changed_settings_give_a_new_version_and_keep_the_old(processed_root):
    build_campaign(processed_root, CAMPAIGN)
    d = maps_dir(processed_root, CAMPAIGN)
    before = _tree_bytes(d / "v0001")
    write_processed(processed_root, synthetic_points(), reduction_meta(settings_sha256="c" * 64))
    second = build_campaign(processed_root, CAMPAIGN)
    third = build_campaign(processed_root, CAMPAIGN, settings=BuildSettings(torque_axis="set"))
    assert (second.version, third.version) == ("v0002", "v0003")
    assert len({second.content_sha256, third.content_sha256}) == 2
    assert _tree_bytes(d / "v0001") == before
    assert read_artefact(d).version == "v0003" and read_artefact(d, "2").version == "v0002"
    assert resolve_version(d, "v0001") == "v0001"


def test_crash_mid_write_leaves_previous_version_and_no_half_artefact(processed_root, monkeypatch):
    build_campaign(processed_root, CAMPAIGN)
    d = maps_dir(processed_root, CAMPAIGN)
    write_processed(processed_root, synthetic_points(), reduction_meta(settings_sha256="d" * 64))

    def crash(*args, **kwargs):
        raise KeyboardInterrupt("power cut while writing the manifest")

    monkeypatch.setattr(art_mod, "atomic_write_json", crash)
    with pytest.raises(KeyboardInterrupt):
        build_campaign(processed_root, CAMPAIGN)
    assert sorted(p.name for p in d.iterdir()) == ["v0001"]
    assert read_artefact(d).version == "v0001"


def test_leftovers_of_a_hard_crash_are_ignored(processed_root):
    build_campaign(processed_root, CAMPAIGN)
    d = maps_dir(processed_root, CAMPAIGN)
    (d / ".tmp-v0002-deadbeef").mkdir()  # killed before the rename
    (d / ".tmp-v0002-deadbeef" / "map.parquet").write_bytes(b"half")
    (d / "v0002").mkdir()  # a folder another writer is filling, or someone made by hand
    assert list_versions(d) == ["v0001"] and read_artefact(d).version == "v0001"
    write_processed(processed_root, synthetic_points(), reduction_meta(settings_sha256="e" * 64))
    assert build_campaign(processed_root, CAMPAIGN).version == "v0003"  # never reuses a number


def test_corrupt_table_or_edited_manifest_refused(processed_root):
    import pyarrow.parquet as pq

    from benchkit.io.atomic import atomic_write_parquet

    build_campaign(processed_root, CAMPAIGN)
    d = maps_dir(processed_root, CAMPAIGN)
    table = pq.read_table(d / "v0001" / "map.parquet").to_pandas()
    good = table.copy()
    table.loc[17, "torque_loss_nm"] += 0.001  # one cell edited by 1e-3 N·m
    atomic_write_parquet(d / "v0001" / "map.parquet", table)
    with pytest.raises(InputError, match="content hash does not match"):
        read_artefact(d)
    atomic_write_parquet(d / "v0001" / "map.parquet", good)
    assert read_artefact(d).version == "v0001"
    manifest = json.loads((d / "v0001" / "manifest.json").read_text())
    manifest["inputs"]["raw_sha256"] = "f" * 64  # an edited manifest no longer matches its hash
    (d / "v0001" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="content hash does not match"):
        read_artefact(d)
    assert read_artefact(d, verify=False).version == "v0001"


def test_missing_artefact_and_unknown_version_are_clear(processed_root):
    d = maps_dir(processed_root, CAMPAIGN)
    with pytest.raises(InputError, match="no map artefact"):
        read_artefact(d)
    build_campaign(processed_root, CAMPAIGN)
    with pytest.raises(InputError, match="versions: v0001"):
        read_artefact(d, "v0007")


def test_missing_inputs_are_input_errors(tmp_path, processed_root):
    (processed_root / CAMPAIGN / "reduction.json").write_text("{}")
    with pytest.raises(InputError, match="raw_sha256"):
        build_campaign(processed_root, CAMPAIGN)
    with pytest.raises(InputError, match="campaigns with one: synthetic"):
        select_campaigns(processed_root, "nope")
    with pytest.raises(InputError, match=f"run `benchkit reduce <campaign folder> --out {tmp_path / 'empty'}` first"):
        select_campaigns(tmp_path / "empty")


def test_raw_tree_hash_recorded_not_hashed(tmp_path, processed_root):
    raw = tmp_path / "raw" / CAMPAIGN
    raw.mkdir(parents=True)
    (raw / "runs.csv").write_text("file,kind\n")
    res = build_campaign(processed_root, CAMPAIGN, raw_root=tmp_path / "raw")
    m = read_artefact(maps_dir(processed_root, CAMPAIGN)).manifest
    assert len(m["inputs"]["raw_tree_sha256"]) == 64
    assert not build_campaign(processed_root, CAMPAIGN).written  # same content without --raw
    assert res.version == "v0001"
    with pytest.raises(InputError, match="no raw campaign folder"):
        build_campaign(processed_root, CAMPAIGN, raw_root=tmp_path / "nowhere")


def test_load_lookup_reads_latest(processed_root, mapset):
    from benchkit.maps import load_lookup

    build_campaign(processed_root, CAMPAIGN)
    look = load_lookup(maps_dir(processed_root, CAMPAIGN), "interpolated", bound="upper")
    assert look.method == "interpolated"
    assert look.torque_loss_nm(0.7, 2000.0, 100.0) == mapset.loss_upper_nm[2, 1, 4]
