"""Physics of the rig's own equipment runs, checked before their losses correct any CVT point.

An equipment run (the rig without the CVT) measures a loss: the motor drives bearings, couplings
and joints, so the torque it logs is positive in the power-flow direction, of the size the rig
states, and it rises with speed (bearing, seal and windage losses all do). Checked here:

1. **sign** (run): a loss below zero beyond the sensor's zero accuracy is a flipped sign; the run
   is excluded.
2. **stated range** (run): ``campaign.json`` ``equipment_loss_range_nm``
   (``{"input_equipment": 5, "output_equipment": 20}``, largest loss in N·m) where the rig states
   it; a run beyond it is excluded.
3. **rising with speed** (campaign): the mean loss per set speed must not fall from one speed to
   the next by more than a t test at :data:`FALL_ALPHA` allows (standard errors from the repeat
   scatter pooled over the speeds, their degrees of freedom); a fall fails the campaign's gate,
   naming the runs of both speeds.
4. **some left** (campaign): a kind of equipment run the campaign lists whose runs were all
   excluded fails the gate (its loss would silently become 0 or the paper's curves).

A CVT campaign whose points show the equipment's error only through the points (every run x 10)
is caught by the campaign's physics (:mod:`benchkit.reduce.physics`), which names these runs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats as sps

from benchkit.io.plausible import stated_numbers

#: equipment kind -> (the channel holding its loss, the set-speed column)
LOSS_CHANNEL = {
    "input_equipment": ("input_torque_nm", "set_input_speed_rpm"),
    "output_equipment": ("output_torque_nm", "set_output_speed_rpm"),
}
#: false-alarm rate of the "falls with speed" test per pair of neighbouring speeds (a steady rise
#: is physics; the test is one-sided against the pooled repeat scatter)
FALL_ALPHA = 1e-4


def stated_ranges(extra: dict | None, source) -> dict[str, float]:
    """``campaign.json``'s ``equipment_loss_range_nm`` (kind -> largest loss [N·m]); {} when absent."""
    return stated_numbers(
        extra,
        "equipment_loss_range_nm",
        LOSS_CHANNEL,
        source,
        '{"input_equipment": <largest loss in N·m>, "output_equipment": <largest loss in N·m>}',
    )


def _zero_accuracy(sensors: dict, channel: str) -> float:
    s = sensors.get(channel)
    return 0.0 if s is None or s.accuracy_of == "reading" else s.accuracy_class_pct / 100.0 * s.full_scale


def run_problems(runs: pd.DataFrame, sensors: dict, ranges: dict[str, float]) -> pd.Series:
    """Rules 1 and 2 for the used equipment runs of ``runs``: a reason per run, "" where fine."""
    reasons = [""] * len(runs)
    kinds = runs["kind"].to_numpy()
    for kind, (ch, _) in LOSS_CHANNEL.items():
        rows = np.flatnonzero(kinds == kind)
        zero = _zero_accuracy(sensors, ch)
        for i, loss in zip(rows, runs[ch].to_numpy(float)[rows]):
            if loss < -zero:
                reasons[i] = (
                    f"{kind} loss {ch} = {loss:.4g} N·m is negative (beyond the sensor's zero accuracy {zero:.2g} "
                    "N·m): the rig's motor drives its own equipment, so a loss is positive in the power-flow "
                    "direction (data contract 1.3): likely cause: the torque channel's sign is flipped"
                )
            elif kind in ranges and loss > ranges[kind]:
                reasons[i] = (
                    f"{kind} loss {ch} = {loss:.4g} N·m is beyond the rig's stated range ({ranges[kind]:g} N·m, "
                    f"campaign.json equipment_loss_range_nm.{kind}): a unit or scale error?"
                )
    return pd.Series(reasons, index=runs.index, dtype=object)


def _falls(set_speed: np.ndarray, loss: np.ndarray, files: list[str], kind: str) -> str | None:
    """Rule 3 for the used runs of ``kind``: their set speeds, losses [N·m] and files."""
    g = pd.Series(loss, index=set_speed).groupby(level=0)
    stats = pd.DataFrame({"mean": g.mean(), "std": g.std(), "size": g.size()})
    dof = np.where(stats["size"] > 1, stats["size"] - 1.0, 0.0)
    if len(stats) < 2 or dof.sum() == 0:
        return None
    pooled = np.sqrt(np.nansum(dof * stats["std"].to_numpy(float) ** 2) / dof.sum())
    se = pooled / np.sqrt(stats["size"].to_numpy(float))
    m, speeds = stats["mean"].to_numpy(float), stats.index.to_numpy(float)
    critical = float(sps.t.ppf(1.0 - FALL_ALPHA, dof.sum()))
    for k in range(len(m) - 1):
        if m[k] - m[k + 1] > critical * np.hypot(se[k], se[k + 1]):
            at = {s: sorted(f for f, v in zip(files, set_speed) if v == s) for s in (speeds[k], speeds[k + 1])}
            return (
                f"{kind} loss falls with speed: {m[k]:.3g} N·m at {speeds[k]:g} r/min "
                f"({', '.join(at[speeds[k]])}) but {m[k + 1]:.3g} N·m at {speeds[k + 1]:g} r/min "
                f"({', '.join(at[speeds[k + 1]])}), {(m[k] - m[k + 1]) / np.hypot(se[k], se[k + 1]):.0f} standard "
                "errors: a bearing, seal or joint loss rises with speed; check those runs (sign, unit, set speed)"
            )
    return None


def campaign_problems(runs: pd.DataFrame) -> list[str]:
    """Rules 3 and 4 over every listed equipment run of ``runs`` (``status`` used or excluded)."""
    out = []
    kinds, status, files = runs["kind"].to_numpy(), runs["status"].to_numpy(), runs["file"].to_numpy()
    for kind, (ch, set_col) in LOSS_CHANNEL.items():
        listed = np.flatnonzero(kinds == kind)
        used = listed[status[listed] == "used"]
        if len(listed) and not len(used):
            out.append(
                f"every one of the {len(listed)} {kind} runs was excluded (first: {runs['file'].iloc[listed[0]]}: "
                f"{runs['reason'].iloc[listed[0]]}): the CVT points cannot be corrected for that loss"
            )
            continue
        fall = (
            _falls(runs[set_col].to_numpy(float)[used], runs[ch].to_numpy(float)[used], files[used].tolist(), kind)
            if len(used)
            else None
        )
        if fall:
            out.append(fall)
    return out
