"""Fleet table numbers: finite and in a physical range, or the row is refused with its column named."""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import pandas as pd
import pytest

from benchkit.io.fleet import read_fleet

EPA = files("benchkit.data") / "epa" / "epa_2022_cvt_calibration.csv"


@pytest.mark.parametrize("col, value", [("target_a_lbf", 0.0), ("target_c_lbf_per_mph2", 0.0),
                                        ("etw_lb", np.inf), ("axle_ratio", np.nan), ("ftp_mpg", 1e308)])
def test_implausible_fleet_value_refuses_the_row(tmp_path, col, value):
    with EPA.open() as fh:
        df = pd.read_csv(fh).head(4)
    df[col] = df[col].astype(float)
    df.loc[1, col] = value
    if col == "target_a_lbf":  # zero road load: all three coefficients zero
        df.loc[1, ["target_b_lbf_per_mph", "target_c_lbf_per_mph2"]] = 0.0
    df.to_csv(tmp_path / "f.csv", index=False)
    ft = read_fleet(tmp_path / "f.csv")
    assert len(ft.rows) == 3 and [r["row"] for r in ft.refused] == [2]
    assert f"'{col}'" in ft.refused[0]["reason"]


def test_the_bundled_epa_table_is_all_plausible():
    ft = read_fleet(EPA)
    assert ft.refused == [] and len(ft.rows) == 75
