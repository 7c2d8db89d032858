"""Readers of the contract's small CSV tables: engine maps and the CVT ratio schedule.

One helper (:func:`read_numeric_csv`) reads a CSV with named numeric columns and refuses, with the
file, row and column named, anything unreadable, missing, empty, not a number or not finite. The
readers return plain validated grids; ``benchkit.sim`` turns them into its components.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.errors import InputError

#: the names a schedule's second axis may have: the throttle opening alpha (Eq. 46, the
#: contract's column) or the accelerator pedal of a TCU keyed by pedal
SCHEDULE_AXES = ("throttle_pct", "pedal_pct")


def read_numeric_csv(path: str | Path, columns: tuple[str, ...]) -> pd.DataFrame:
    """The CSV at ``path`` with ``columns`` as floats (other columns kept as read).

    Raises :class:`InputError` naming the file (and row or column) when it cannot be read, a
    column is missing, or a value is empty, not a number or not finite.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(path, f"unreadable CSV: {exc}") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise InputError(path, f"columns {missing} are missing; found {list(df.columns)}", channel=missing[0])
    if df.empty:
        raise InputError(path, "the table has no rows")
    num = df[list(columns)].apply(pd.to_numeric, errors="coerce")
    bad = ~np.isfinite(num.to_numpy(dtype=float)).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        col = next(c for c in columns if not np.isfinite(float(num[c].iloc[row])))
        raise InputError(
            path, f"value {df[col].iloc[row]!r} is empty, not a number or not finite", row=row + 1, channel=col
        )
    df[list(columns)] = num.astype(float)
    return df


def _full_grid(df: pd.DataFrame, path: Path, index: str, columns: str, values: str, what: str) -> pd.DataFrame:
    grid = df.pivot_table(index=index, columns=columns, values=values, aggfunc="mean")
    if grid.isna().any().any():
        raise InputError(path, f"the {what} is not a full grid: some {index} x {columns} cells are missing")
    return grid


@dataclass(frozen=True)
class ScheduleTable:
    """A CVT ratio schedule: target input speed [r/min] over vehicle speed [km/h] x ``axis`` [%]."""

    vehicle_speeds_kmh: list[float]
    axis: str
    axis_pct: list[float]
    input_speed_rpm: list[list[float]]
    source: str


def read_schedule_table(path: str | Path) -> ScheduleTable:
    """Read ``vehicle_speed_kmh, throttle_pct | pedal_pct, input_speed_rpm`` (a full grid).

    The second axis names what the TCU looks its table up with: ``throttle_pct`` (Eq. 46's
    throttle opening alpha, the contract's column) or ``pedal_pct`` (the accelerator pedal);
    anything else, both at once, values outside 0..100 % or a non-positive input speed are refused.
    """
    path = Path(path)
    try:
        head = pd.read_csv(path, nrows=0)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(path, f"unreadable CSV: {exc}") from None
    axes = [a for a in SCHEDULE_AXES if a in head.columns]
    if len(axes) != 1:
        extra = [c for c in head.columns if c not in ("vehicle_speed_kmh", "input_speed_rpm")]
        what = "both" if len(axes) > 1 else f"neither (found {extra})"
        raise InputError(
            path,
            f"the schedule's second axis must be one column named {' or '.join(SCHEDULE_AXES)}; it has {what}",
            channel=(axes[1] if len(axes) > 1 else (extra[0] if extra else None)),
        )
    axis = axes[0]
    df = read_numeric_csv(path, ("vehicle_speed_kmh", axis, "input_speed_rpm"))
    out = (df[axis] < 0.0) | (df[axis] > 100.0)
    if out.any():
        row = int(np.flatnonzero(out)[0])
        raise InputError(path, f"{axis} {df[axis].iloc[row]:g} is outside 0..100 %", row=row + 1, channel=axis)
    for col, ok in (
        ("vehicle_speed_kmh", df["vehicle_speed_kmh"] >= 0.0),
        ("input_speed_rpm", df["input_speed_rpm"] > 0.0),
    ):
        if not ok.all():
            row = int(np.flatnonzero(~ok.to_numpy())[0])
            raise InputError(
                path,
                f"{col} {df[col].iloc[row]:g} must be {'>= 0' if col.startswith('v') else '> 0'}",
                row=row + 1,
                channel=col,
            )
    grid = _full_grid(df, path, "vehicle_speed_kmh", axis, "input_speed_rpm", "schedule")
    if len(grid.index) < 2 or len(grid.columns) < 2:
        raise InputError(path, f"the schedule must be a full grid of at least 2 vehicle speeds x 2 {axis} values")
    return ScheduleTable(
        grid.index.astype(float).tolist(),
        axis,
        grid.columns.astype(float).tolist(),
        grid.to_numpy(float).tolist(),
        str(path),
    )


@dataclass(frozen=True)
class EngineTables:
    """An engine's full-load and motoring curves and its fuel map, validated."""

    speeds_rpm: list[float]
    max_torque_nm: list[float]
    motoring_torque_nm: list[float]
    fuel_speeds_rpm: list[float]
    fuel_torques_nm: list[float]
    fuel_g_per_s: list[list[float]]


def read_engine_tables(fuel_map: str | Path, full_load: str | Path) -> EngineTables:
    """Read the contract's engine CSVs: ``speed_rpm, max_torque_nm, motoring_torque_nm`` (motoring
    zero or negative) and the fuel map ``speed_rpm, torque_nm, fuel_g_per_s`` on a full grid."""
    fl = read_numeric_csv(full_load, ("speed_rpm", "max_torque_nm", "motoring_torque_nm")).sort_values("speed_rpm")
    if (fl["motoring_torque_nm"] > 0).any():
        raise InputError(full_load, "motoring_torque_nm must be zero or negative", channel="motoring_torque_nm")
    if not (fl["max_torque_nm"] > fl["motoring_torque_nm"]).all():
        raise InputError(
            full_load, "max_torque_nm must exceed motoring_torque_nm at every speed", channel="max_torque_nm"
        )
    if fl["speed_rpm"].duplicated().any() or len(fl) < 2:
        raise InputError(full_load, "speed_rpm must hold at least 2 distinct speeds", channel="speed_rpm")
    fm = read_numeric_csv(fuel_map, ("speed_rpm", "torque_nm", "fuel_g_per_s"))
    if (fm["fuel_g_per_s"] < 0).any():
        row = int(np.flatnonzero((fm["fuel_g_per_s"] < 0).to_numpy())[0])
        raise InputError(fuel_map, "fuel_g_per_s must not be negative", row=row + 1, channel="fuel_g_per_s")
    grid = _full_grid(fm, Path(fuel_map), "speed_rpm", "torque_nm", "fuel_g_per_s", "fuel map")
    if len(grid.index) < 2 or len(grid.columns) < 2:
        raise InputError(fuel_map, "the fuel map must be a full grid of at least 2 speeds x 2 torques")
    return EngineTables(
        fl["speed_rpm"].tolist(),
        fl["max_torque_nm"].tolist(),
        fl["motoring_torque_nm"].tolist(),
        grid.index.astype(float).tolist(),
        grid.columns.astype(float).tolist(),
        grid.to_numpy(float).tolist(),
    )


def read_throttle_map(path: str | Path) -> tuple[list[float], list[float], list[list[float]]]:
    """Read a throttle map ``speed_rpm, throttle_pct, torque_nm`` (Eq. 1, vehicle.json
    ``engine.throttle_map``): a full grid, throttle within 0..100 % with at least two values,
    engine torque not falling as the throttle opens. Returns (speeds, throttles, torque rows)."""
    path = Path(path)
    df = read_numeric_csv(path, ("speed_rpm", "throttle_pct", "torque_nm"))
    bad = (df["throttle_pct"] < 0.0) | (df["throttle_pct"] > 100.0)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(
            path,
            f"throttle_pct {df['throttle_pct'].iloc[row]:g} is outside 0..100 %",
            row=row + 1,
            channel="throttle_pct",
        )
    grid = _full_grid(df, path, "speed_rpm", "throttle_pct", "torque_nm", "throttle map")
    if len(grid.index) < 2 or len(grid.columns) < 2:
        raise InputError(path, "the throttle map must be a full grid of at least 2 speeds x 2 throttles")
    z = grid.to_numpy(float)
    falling = np.diff(z, axis=1) < 0
    if falling.any():
        i = int(np.flatnonzero(falling.any(axis=1))[0])
        raise InputError(
            path,
            f"torque_nm falls as the throttle opens at speed_rpm {grid.index[i]:g}: the map "
            "must not decrease in throttle_pct",
            channel="torque_nm",
        )
    return grid.index.astype(float).tolist(), grid.columns.astype(float).tolist(), z.tolist()
