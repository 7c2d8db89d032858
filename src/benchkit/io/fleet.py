"""EPA-style fleet table: one row per test car (the columns of the US EPA Test Car List as in
the bundled ``benchkit/data/epa/epa_2022_cvt_calibration.csv``). Extra columns are kept; missing ones are a
clear error naming them; a row with a bad value is left out with the reason."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.errors import InputError

#: columns a fleet table must have, with their plausible range (None: text)
FLEET_COLUMNS: dict[str, tuple[float, float] | None] = {
    "make": None,
    "model": None,
    "test_vehicle_id": None,
    "displacement_l": (0.5, 8.0),
    "rated_hp": (40.0, 800.0),
    "etw_lb": (1500.0, 8000.0),
    "axle_ratio": (1.5, 10.0),
    "n_v_ratio": (10.0, 80.0),
    "target_a_lbf": (5.0, 200.0),
    "target_b_lbf_per_mph": (-5.0, 5.0),
    "target_c_lbf_per_mph2": (0.005, 0.2),
    "ftp_mpg": (5.0, 150.0),
    "hwfet_mpg": (5.0, 150.0),
}
#: optional measured columns (NaN allowed: that bag is then not compared)
OPTIONAL_COLUMNS = ("ftp_bag1_mpg", "ftp_bag2_mpg", "ftp_bag3_mpg", "drive_system_code", "cylinders", "engine_code")


@dataclass
class FleetTable:
    """Usable rows (contract columns + ``row``, 1-based) and refused rows with reasons."""

    rows: pd.DataFrame
    refused: list[dict]


def read_fleet(path: str | Path) -> FleetTable:
    """Read and validate a fleet CSV (see module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "fleet table not found")
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise InputError(path, f"not a readable CSV table: {str(exc).strip()}") from None
    missing = [c for c in FLEET_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(
            path, f"required columns missing: {', '.join(missing)}; found {list(df.columns)}", channel=missing[0]
        )
    good, refused = [], []
    for k, rec in enumerate(df.to_dict("records"), start=1):
        problem = _row_problem(rec)
        if problem:
            refused.append(
                {
                    "row": k,
                    "test_vehicle_id": str(rec.get("test_vehicle_id", "")),
                    "reason": f"{path.name} row {k}: {problem}",
                }
            )
        else:
            good.append({"row": k, **rec})
    rows = pd.DataFrame(good)
    for c in OPTIONAL_COLUMNS:
        if c not in rows.columns:
            rows[c] = np.nan
    return FleetTable(rows=rows, refused=refused)


def _row_problem(rec: dict) -> str | None:
    for col, rng in FLEET_COLUMNS.items():
        v = rec.get(col)
        if rng is None:
            if v is None or (isinstance(v, float) and np.isnan(v)) or str(v).strip() == "":
                return f"'{col}' is empty"
            continue
        if v is None:
            return f"'{col}' is empty"
        try:
            x = float(v)
        except (TypeError, ValueError):
            return f"'{col}' = '{v}' is not a number"
        if not np.isfinite(x) or not rng[0] <= x <= rng[1]:
            return f"'{col}' = {v} is outside the plausible range {rng[0]:g}..{rng[1]:g}"
    for col in ("ftp_bag1_mpg", "ftp_bag2_mpg", "ftp_bag3_mpg"):
        v = rec.get(col)
        if v is not None and not (isinstance(v, float) and np.isnan(v)):
            try:
                if not 5.0 <= float(v) <= 150.0:
                    return f"'{col}' = {v} is outside the plausible range 5..150"
            except (TypeError, ValueError):
                return f"'{col}' = '{v}' is not a number"
    return None
