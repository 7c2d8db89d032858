"""Simulator fixtures. Every physics check runs both ways, as pvlib runs ``spa.py``: with the
kernel compiled by numba, and with the same source as plain Python (``implementation``)."""

from __future__ import annotations

import pandas as pd
import pytest

from benchkit.sim.loop import IMPLEMENTATIONS


@pytest.fixture(scope="session")
def sim_maps(paper_campaign, tmp_path_factory):
    """The sample campaign's maps, reduced and built once for the simulator tests."""
    from benchkit.maps import build_maps
    from benchkit.reduce.campaign import ReduceSettings, reduce_campaign

    res = reduce_campaign(paper_campaign, tmp_path_factory.mktemp("sim"), ReduceSettings(workers=1))
    return build_maps(pd.read_parquet(f"{res.out_dir}/points.parquet"), campaign=res.campaign)


@pytest.fixture(scope="module", params=IMPLEMENTATIONS)
def implementation(request) -> str:
    """``compiled`` and ``python``: each test that takes it runs once each way."""
    return request.param
