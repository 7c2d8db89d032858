"""VECTO .vtlm and CSV exports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.maps.artefact import MAP_COLUMN_NAMES
from benchkit.maps.export import VTLM_HEADER, export_csv, export_vtlm, vtlm_text

VECTO_SAMPLE = Path("/work/shared/data/vecto/sample_indirect_gear.vtlm")


def _read_vtlm(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, comment="#")


def test_header_is_vectos():
    if VECTO_SAMPLE.is_file():  # the reference file lives outside the repository
        assert VECTO_SAMPLE.read_text().splitlines()[0] == VTLM_HEADER
    assert VTLM_HEADER == "Input Speed [rpm],Input Torque [Nm],Torque Loss [Nm]"


def test_one_file_per_ratio_covering_negative_torque(tmp_path, mapset):
    paths = export_vtlm(mapset, tmp_path, comment="artefact v0001")
    assert [p.name for p in paths] == [f"synthetic_r{r:.3f}.vtlm" for r in mapset.ratios]
    text = paths[1].read_text()
    assert text.splitlines()[0] == VTLM_HEADER and "# artefact v0001" in text
    df = _read_vtlm(paths[1])
    assert list(df.columns) == VTLM_HEADER.split(",")
    assert len(df) == 5 * 21  # 5 speeds x (10 negative, zero, 10 positive) torques
    loss, torque = df["Torque Loss [Nm]"], df["Input Torque [Nm]"]
    assert (loss[torque != 0] > 0).all() and (loss >= 0).all()
    # grid rows carry the map (printed to 4 decimals: 5e-5 N·m rounding)
    row = df[(df["Input Speed [rpm]"] == 2000) & (torque == 120)]
    assert abs(row["Torque Loss [Nm]"].item() - mapset.loss_nm[2, 1, 5]) <= 5e-5
    pos = df[torque > 0].sort_values(["Input Speed [rpm]", "Input Torque [Nm]"])["Torque Loss [Nm]"]
    neg = df[torque < 0].sort_values(["Input Speed [rpm]", "Input Torque [Nm]"], ascending=[True, False])
    assert np.array_equal(pos.to_numpy(), neg["Torque Loss [Nm]"].to_numpy())  # mirrored


def test_custom_grid_extends_by_the_lookup_rule(mapset):
    text = vtlm_text(mapset, 0.7, speeds_rpm=[0, 6000], torques_nm=[-400, 0, 400], method="interpolated")
    rows = [tuple(map(float, line.split(","))) for line in text.splitlines() if not line.startswith(("#", "I"))]
    assert [r[:2] for r in rows] == [(0, -400), (0, 0), (0, 400), (6000, -400), (6000, 0), (6000, 400)]
    assert rows[1][2] == 0.0 and rows[0][2] == rows[2][2] > mapset.loss_nm[0, 1, 9]


def test_csv_is_the_map_table(tmp_path, mapset):
    path = export_csv(mapset, tmp_path / "map.csv")
    df = pd.read_csv(path, keep_default_na=False)
    assert list(df.columns) == MAP_COLUMN_NAMES and len(df) == 250
    cell = df[(df.input_speed_band_rpm == 2000) & (df.ratio == 0.7) & (df.input_torque_nm == 100)]
    assert cell["flags"].item() == "outlier_repeat"
    # %.6g printing: 6 significant digits of a ~10 N·m value
    assert abs(cell.torque_loss_nm.item() - mapset.loss_nm[2, 1, 4]) < 1e-4


def test_xlsx_one_sheet_per_band_with_bounds_and_units(tmp_path, mapset):
    from openpyxl import load_workbook

    from benchkit.maps.export import export_xlsx

    path = export_xlsx(mapset, tmp_path / "m.xlsx", about="v0001")
    wb = load_workbook(path, read_only=True)
    assert wb.sheetnames == [f"{s:g} rpm" for s in mapset.speeds_rpm] + ["about"]
    rows = list(wb["2000 rpm"].iter_rows(values_only=True))
    assert rows[0][:8] == ("ratio [-]", "input torque T_H,in [N·m]", "torque loss mean [N·m]",
                           "torque loss lower [N·m]", "torque loss upper [N·m]", "efficiency mean [-]",
                           "efficiency lower [-]", "efficiency upper [-]")
    assert len(rows) == 1 + mapset.ratios.size * mapset.torques_nm.size
    s, r, t = 2, 1, 5  # band 2000 r/min, the second ratio, 120 N·m: the values are the map's, unrounded
    row = rows[1 + r * mapset.torques_nm.size + t]
    assert row[0] == mapset.ratios[r] and row[1] == mapset.torques_nm[t] == 120
    assert row[2:5] == (mapset.loss_nm[s, r, t], mapset.loss_lower_nm[s, r, t], mapset.loss_upper_nm[s, r, t])
    assert row[5:8] == (mapset.efficiency[s, r, t], mapset.efficiency_lower[s, r, t],
                        mapset.efficiency_upper[s, r, t])
    for row in rows[1:]:  # invariants: bounds ordered
        assert row[3] <= row[2] <= row[4] and row[6] <= row[5] <= row[7]
    wb.close()
