"""A whole campaign's physics: losses a transmission cannot have fail the campaign, the cause named.

Each torque sweep (one nominal ratio and set speed, three or more set torques) of the ``cvt``
runs is fitted robustly (Theil-Sen) as loss = L0 + (1 - eta_inc) T_H,in:

* **incremental efficiency** eta_inc, the share of each added N·m of input that reaches the
  output. It lies in (0, 1] for any transmission; a mechanical one (belt, chain, toroidal,
  gears) loses 3..15 % of each added N·m, so the campaign's median below
  :data:`MIN_INCREMENTAL_EFFICIENCY` (``campaign.json`` ``min_incremental_efficiency`` for a
  hydrostatic unit) is a unit or scale error, at or below 0 a sign error, above 1 more power out
  than in;
* **no-load loss** L0: a CVT's pump and drag lose torque at no load, so L0 >= 0. L0 below
  -(3 standard errors + :data:`L0_ALLOWANCE_NM`) means the equipment losses subtracted from the
  points are too large: at every ratio of a speed by the same input-referred amount, the
  input-equipment runs at that speed; by an amount that grows with 1 / (i i0), the
  output-equipment runs. The message names those runs.

Each failure is a message; any one fails the campaign's gate (nothing is committed).
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd

from benchkit.reduce.causes import NM_PER_LBFFT
from benchkit.reduce.grouping import group_rows, median

#: the smallest median incremental efficiency accepted for a mechanical transmission [-]
MIN_INCREMENTAL_EFFICIENCY = 0.75
#: how far above 1 the median incremental efficiency may lie (noise, slip measured as loss) [-]
MAX_INCREMENTAL_EXCESS = 0.02
#: a linear fit of a convex loss underestimates the no-load loss by a few tenths of a N·m [N·m]
L0_ALLOWANCE_NM = 0.5
#: runs named in a message at most
MAX_NAMED = 6


def theil_sen(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the Theil-Sen line: the median of the pairwise slopes, the median of
    y - slope t (robust against a few bad points; pairs at one abscissa are left out)."""
    i, j = _pairs(len(t))
    dt = t[j] - t[i]
    keep = dt != 0
    slope = float(median((y[j] - y[i])[keep] / dt[keep]))
    return slope, float(median(y - slope * t))


@functools.lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs i < j of ``n`` points (``np.triu_indices(n, 1)``), made once per ``n``."""
    return np.triu_indices(n, 1)


def sweeps(cvt: pd.DataFrame, i0: float) -> pd.DataFrame:
    """One row per torque sweep: ratio, speed, eta_inc, L0 [N·m] and L0's standard error."""
    ratio, speed, set_t, t_all, y_all, gears = (
        cvt[c].to_numpy(float)
        for c in (
            "set_ratio",
            "set_input_speed_rpm",
            "set_input_torque_nm",
            "cvt_input_torque_nm",
            "torque_loss_nm",
            "ratio_measured",
        )
    )
    rows = []
    for g in group_rows(ratio, speed):
        t, y = t_all[g], y_all[g]
        ok = np.isfinite(t) & np.isfinite(y)
        t, y = t[ok], y[ok]
        torques = set_t[g][ok]
        if len(np.unique(torques[~np.isnan(torques)])) < 3:
            continue
        slope, icpt = theil_sen(t, y)
        resid = y - icpt - slope * t
        s = 1.4826 * float(median(np.abs(resid - median(resid))))
        se = s * np.sqrt(1.0 / len(t) + t.mean() ** 2 / max(np.sum((t - t.mean()) ** 2), 1e-12))
        gear = float(np.nanmean(gears[g])) * i0
        rows.append(
            {
                "set_ratio": ratio[g[0]],
                "set_input_speed_rpm": speed[g[0]],
                "gear": gear,
                "eta_inc": 1.0 - slope,
                "l0_nm": icpt,
                "l0_se_nm": se,
            }
        )
    return pd.DataFrame(rows, columns=["set_ratio", "set_input_speed_rpm", "gear", "eta_inc", "l0_nm", "l0_se_nm"])


def _named(files: list[str]) -> str:
    files = sorted(files)
    return ", ".join(files[:MAX_NAMED]) + (f" and {len(files) - MAX_NAMED} more" if len(files) > MAX_NAMED else "")


def _efficiency_failure(eta: float, floor: float) -> str | None:
    where = f"the median incremental efficiency over the torque sweeps is {eta:.3f}"
    if eta <= 0.0:
        return (
            f"{where} (the output torque falls as the input torque rises): likely cause: output_torque_nm with its "
            "sign flipped in the CVT logs (the contract's torques are positive in the power-flow direction)"
        )
    if eta < floor:
        fix = eta * NM_PER_LBFFT
        cause = (
            f"output_torque_nm logged in lbf·ft in the CVT logs (x {NM_PER_LBFFT:.4f} gives {fix:.3f})"
            if floor <= fix <= 1.0 + MAX_INCREMENTAL_EXCESS
            else "a torque channel's unit or scale, or final_drive_ratio in campaign.json"
        )
        return (
            f"{where}, below the {floor:g} a mechanical transmission keeps of each added N·m "
            f"(campaign.json min_incremental_efficiency): likely cause: {cause}"
        )
    if eta > 1.0 + MAX_INCREMENTAL_EXCESS:
        fix = eta / NM_PER_LBFFT
        cause = (
            f"input_torque_nm logged in lbf·ft in the CVT logs (/ {NM_PER_LBFFT:.4f} gives {fix:.3f})"
            if floor <= fix <= 1.0 + MAX_INCREMENTAL_EXCESS
            else "a torque channel's unit or scale, or final_drive_ratio in campaign.json"
        )
        return f"{where}: more torque reaches the output than is added at the input: likely cause: {cause}"
    return None


def _l0_failure(sw: pd.DataFrame, ie_runs: pd.DataFrame, oe_runs: pd.DataFrame) -> str | None:
    is_neg = sw["l0_nm"] < -(3.0 * sw["l0_se_nm"] + L0_ALLOWANCE_NM)
    if not is_neg.any():
        return None
    neg = sw[is_neg]
    speeds = sorted(neg["set_input_speed_rpm"].unique())
    deficit = -neg["l0_nm"].to_numpy(float)
    where = (
        f"the no-load loss (the torque loss extrapolated to zero input torque) is -{deficit.max():.3g}..-"
        f"{deficit.min():.3g} N·m at {len(neg)} of {len(sw)} torque sweeps (speeds "
        f"{', '.join(f'{s:g}' for s in speeds)} r/min); a CVT's pump and drag make it positive"
    )
    # the input side shifts every ratio of a speed alike; the output side by its loss / (i i0), so it
    # shows at the low gear ratios (overdrive) first
    share = is_neg.groupby(sw["set_input_speed_rpm"]).mean()[speeds].mean()
    input_side = share >= 0.8 or oe_runs.empty or float(neg["gear"].median()) >= float(sw["gear"].median())
    if input_side and len(ie_runs):
        files = ie_runs.loc[ie_runs["set_input_speed_rpm"].isin(speeds), "file"].tolist() or ie_runs["file"].tolist()
        return (
            f"{where}: the input-equipment loss subtracted at those speeds is too large by about "
            f"{np.median(deficit):.3g} N·m: likely cause: the input_equipment runs {_named(files)} (unit, scale or "
            "set speed)"
        )
    if not input_side:
        return (
            f"{where}: the output-equipment loss subtracted is too large (by about "
            f"{np.median(deficit * neg['gear'].to_numpy(float)):.3g} N·m at the output shaft): likely cause: the "
            f"output_equipment runs {_named(oe_runs['file'].tolist())} (unit, scale or set speed)"
        )
    return (
        f"{where}: likely cause: a torque channel's zero or unit, or the rig's equipment loss curves in campaign.json"
    )


def campaign_failures(
    cvt: pd.DataFrame, ie_runs: pd.DataFrame, oe_runs: pd.DataFrame, i0: float, floor: float
) -> list[str]:
    """The campaign-level failures (module docstring) of the ``cvt`` runs with Eq. 39-42 columns;
    ``ie_runs``/``oe_runs``: the used equipment runs (to name them)."""
    sw = sweeps(cvt, i0)
    if sw.empty:
        return []
    eff = _efficiency_failure(float(sw["eta_inc"].median()), floor)
    if eff:  # a torque channel's sign or unit is wrong: the no-load loss says nothing more
        return [eff]
    l0 = _l0_failure(sw, ie_runs, oe_runs)
    return [l0] if l0 else []
