"""A sweep larger than MAX_VARIANTS is refused up front, with its variant count, never allocated."""

from __future__ import annotations

import time
import tracemalloc

import pytest
from typer.testing import CliRunner

from benchkit.cli import app
from benchkit.io.errors import InputError
from benchkit.sweep.spec import MAX_VARIANTS, read_spec

HUGE = """name = "huge"
[parameters]
final_drive_ratio = { min = 4.0, max = 6.0, num = 1000 }
mass_kg = { min = 1200, max = 2000, num = 1000 }
road_load_scale = { min = 0.9, max = 1.1, num = 1000 }
"""


def test_a_billion_variant_grid_is_refused_before_allocating(tmp_path):
    spec = tmp_path / "huge.toml"
    spec.write_text(HUGE)
    tracemalloc.start()
    t0 = time.perf_counter()
    r = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--backend", "inprocess"])
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert r.exit_code != 0 and "Traceback" not in r.output
    assert "1,000,000,000 variants" in r.output and f"{MAX_VARIANTS:,}" in r.output and "huge.toml" in r.output
    assert peak < 200e6 and seconds < 20  # the 7.45 GiB design was never built
    assert not (tmp_path / "o").exists()


def test_lhs_samples_beyond_the_limit_are_refused(tmp_path):
    spec = tmp_path / "lhs.toml"
    spec.write_text(HUGE.replace("num = 1000", "num = 2") + f'[design]\nkind = "lhs"\nsamples = {MAX_VARIANTS + 1}\n')
    with pytest.raises(InputError, match="1,000,001 variants"):
        read_spec(spec)
