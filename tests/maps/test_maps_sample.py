"""End to end on the bundled sample campaign: virtual rig -> `benchkit reduce` -> `benchkit maps`.

The paper's statements about its 2000 r/min map (docs/paper-readings.md) are plausibility targets for the
paper-like virtual CVT, not data: the bands below are deliberately loose.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from benchkit.cli import app

# Allowed distance from the paper's stated numbers [-]: 3 percentage points. The virtual unit
# is paper-like, not the paper's, so this checks range and shape (a tenth of the map's
# 30-point span), not finer; it would not catch a 2-point shift such as the torque-axis choice.
PAPER_BAND = 0.03


@pytest.fixture(scope="module")
def sample_show(tmp_path_factory, paper_campaign):
    """`reduce` and `maps` on the session's bundled sample campaign (tests/conftest.py)."""
    root = tmp_path_factory.mktemp("sample")
    runner = CliRunner()
    for args in (["reduce", str(paper_campaign), "--out", str(root / "processed")],
                 ["maps", "build", str(root / "processed"), "--raw", str(paper_campaign.parent)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["maps", "--speed", "2000", "--processed", str(root / "processed"),
                              "--json", "--plots-dir", str(root / "plots")])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), root


@pytest.mark.slow
def test_2000_band_reproduces_the_papers_features(sample_show):
    obj, _ = sample_show
    s = obj["summary"]
    assert s["efficiency_min"] == pytest.approx(0.62, abs=PAPER_BAND)
    assert s["efficiency_max"] == pytest.approx(0.92, abs=PAPER_BAND)
    # highest for ratios 0.7..1.05 at the high torques (120..200 N·m)
    assert all(s["best_ratio_by_torque"][f"{t}"] in (0.7, 1.05) for t in range(120, 201, 20))
    assert set(s["best_torque_by_ratio"].values()) == {200.0}
    assert s["mean_efficiency_over_ratios"] == pytest.approx(0.8771, abs=PAPER_BAND)
    assert s["n_filled"] == 0


@pytest.mark.slow
def test_sample_plots_written(sample_show):
    obj, root = sample_show
    assert len(obj["plots"]) == 4  # Figures 4-6 and the bound width
    assert all((root / "plots" / p.split("/")[-1]).read_bytes()[:4] == b"\x89PNG" for p in obj["plots"])
