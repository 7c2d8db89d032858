"""Relative paths in a sweep spec resolve against the spec file's folder (docs/sweep.md), and the
advice of a missing-map error is a command that works as printed from the working folder."""

from __future__ import annotations

import os
import re
import shlex

import pytest
from typer.testing import CliRunner

from benchkit.cli import app
from benchkit.io.errors import InputError
from benchkit.sweep.base import build_base
from benchkit.sweep.spec import read_spec

SPEC = '''name = "rel"
[base]
preset = "paper-car"
processed = "{processed}"
[parameters]
mass_kg = [1681]
'''


def _spec(folder, processed: str):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "spec.toml"
    path.write_text(SPEC.format(processed=processed))
    return path


def test_processed_resolves_against_the_spec_folder(processed, tmp_path, monkeypatch):
    # the spec lives in tmp/specs/; its `processed` is written relative to that folder, and the
    # working folder is elsewhere (tmp/elsewhere/), where the same relative path means nothing
    spec_dir = tmp_path / "specs"
    rel = os.path.relpath(processed, spec_dir)
    path = _spec(spec_dir, rel)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    spec = read_spec(os.path.relpath(path))
    assert spec.resolve(spec.base.processed).resolve() == processed.resolve()
    assert build_base(spec).map_info["campaign"] == "paper-sample"


def test_missing_map_advice_works_as_printed(small_master, tmp_path, monkeypatch):
    # spec in specs/, processed = "../processed" (the layout of examples/), run from tmp/
    monkeypatch.chdir(tmp_path)
    path = _spec(tmp_path / "specs", "../processed")
    spec = read_spec("specs/spec.toml")
    with pytest.raises(InputError) as info:
        build_base(spec)
    msg = str(info.value)
    assert "base.processed = '../processed'" in msg and "relative to the spec file's folder" in msg
    # the advice names the folder the spec reads, as a path from the working folder
    cmd = re.search(r"benchkit reduce <campaign folder> --out (\S+) && benchkit maps build (\S+?)\)", msg)
    assert cmd and cmd.group(1) == cmd.group(2) == "processed", msg
    # run it as printed (the placeholder filled with a campaign): the same spec then finds its map
    runner = CliRunner()
    for part in msg[msg.index("benchkit reduce"):cmd.end() - 1].split(" && "):
        args = shlex.split(part.replace("<campaign folder>", str(small_master)))[1:]
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
    assert build_base(read_spec(path)).map_info["campaign"] == "small"
