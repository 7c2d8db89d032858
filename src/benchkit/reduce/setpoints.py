"""Measured against set: each run's window-mean speed and torque against its ``runs.csv`` set point.

A rig holds its set point: the window mean of the controlled channel lies within a fraction of a
per cent of it. A run whose mean is further off than :data:`TOLERANCES` allow was run at another
point than ``runs.csv`` says (a point run at 1500 r/min listed at 2000; a set-speed typo 2000 ->
2200 that would make a one-point phantom band) or logged in another unit (speeds in rad/s, a
torque in lbf·ft). It is excluded, the reason naming the channel, both values and the likely
cause (:mod:`benchkit.reduce.causes`; another set value of the campaign it matches).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from benchkit.reduce.causes import SPEED_FACTORS, TORQUE_FACTORS, factor_cause

#: (measured column, set column, relative tolerance, absolute floor, unit) per kind of run: a
#: rig's speed control holds +-0.1 % and its torque control +-0.5 %; 2 % and 3 % (or 2 r/min and
#: 1 N·m, whichever is larger) leave room for a slow controller and still catch a 2000 -> 2200 typo
TOLERANCES: dict[str, tuple[tuple[str, str, float, float, str], ...]] = {
    "cvt": (
        ("input_speed_rpm", "set_input_speed_rpm", 0.02, 2.0, "r/min"),
        ("input_torque_nm", "set_input_torque_nm", 0.03, 1.0, "N·m"),
    ),
    "input_equipment": (("input_speed_rpm", "set_input_speed_rpm", 0.02, 2.0, "r/min"),),
    "output_equipment": (("output_speed_rpm", "set_output_speed_rpm", 0.02, 2.0, "r/min"),),
}


def _cause(measured: float, set_value: float, others: np.ndarray, tol: float, unit: str) -> str:
    what = factor_cause(
        measured / set_value if set_value else np.nan, SPEED_FACTORS if unit == "r/min" else TORQUE_FACTORS
    )
    if what is not None:
        return f"likely cause: the channel was {what}"
    near = others[np.abs(others - measured) <= tol * np.maximum(np.abs(others), 1.0)]
    if near.size:
        return (
            f"it is the set value {near[0]:g} {unit} of other runs: runs.csv lists this run under the wrong set point?"
        )
    return "the rig did not hold the set point, or runs.csv lists the wrong one"


def setpoint_problems(runs: pd.DataFrame) -> pd.Series:
    """A reason per run (index of ``runs``) whose measured speed or torque is off its set point; "" where fine.

    ``runs``: the used runs with their window means and ``set_*`` columns (``runs.parquet``'s names).
    """
    reasons = [""] * len(runs)
    kinds = runs["kind"].to_numpy()
    for kind, checks in TOLERANCES.items():
        rows = np.flatnonzero(kinds == kind)
        if rows.size == 0:
            continue
        for col, set_col, tol, floor, unit in checks:
            m, s = runs[col].to_numpy(float)[rows], runs[set_col].to_numpy(float)[rows]
            others = np.unique(s[np.isfinite(s)])
            with np.errstate(invalid="ignore"):
                off = np.abs(m - s) > np.maximum(tol * np.abs(s), floor)
            for k in np.flatnonzero(off):
                if reasons[rows[k]]:
                    continue  # the first channel off names the run's problem
                dev = f"{100 * (m[k] / s[k] - 1):+.1f} %" if s[k] else f"{m[k] - s[k]:+.3g} {unit}"
                reasons[rows[k]] = (
                    f"measured {col} {m[k]:.4g} {unit} is {dev} from the set {s[k]:g} {unit} in runs.csv (allowed "
                    f"±{100 * tol:g} % or {floor:g} {unit}): {_cause(m[k], s[k], others[others != s[k]], tol, unit)}"
                )
    return pd.Series(reasons, index=runs.index, dtype=object)
