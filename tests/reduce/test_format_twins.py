"""The bundled-size campaign written as MDF4, TDMS and semicolon/decimal-comma CSV reduces to the
points of its CSV twin (same seed, same samples; rig-style names and units, mapped back)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchkit.reduce.campaign import ReduceSettings, reduce_campaign
from benchkit.virtual.rig import RigConfig, write_campaign

#: kN·m -> N·m (x 1000) moves a sample by at most an ulp (1e-16 relative); the loss is the small
#: difference of two large torques and the standard deviations differences of near-equal means,
#: which scale that round-off by up to ~1e3
POINT_RTOL = 1e-10


@pytest.fixture(scope="module")
def csv_points(paper_campaign, tmp_path_factory):
    res = reduce_campaign(paper_campaign, tmp_path_factory.mktemp("twin-csv"), ReduceSettings(workers=1))
    assert res.error is None and res.n_excluded == 0
    return pd.read_parquet(f"{res.out_dir}/points.parquet").set_index("point_id").sort_index()


@pytest.mark.parametrize("fmt", ["mf4", "tdms", "csv-eu"])
def test_bundled_campaign_in_each_format_gives_the_csv_points(fmt, csv_points, tmp_path):
    folder = tmp_path / "raw" / fmt
    write_campaign(RigConfig.for_truth("paper", file_format=fmt), folder)
    res = reduce_campaign(folder, tmp_path / "processed", ReduceSettings(workers=1))
    assert res.error is None and res.n_excluded == 0 and res.n_points == 250
    got = pd.read_parquet(f"{res.out_dir}/points.parquet").set_index("point_id").sort_index()
    assert list(got.index) == list(csv_points.index)
    num = csv_points.select_dtypes("number").columns
    np.testing.assert_allclose(got[num].to_numpy(float), csv_points[num].to_numpy(float), rtol=POINT_RTOL,
                               atol=1e-12)
    assert (got["flags"] == csv_points["flags"]).all()
