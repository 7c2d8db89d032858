"""The checks between the read runs and the points, in order (``docs/reduction.md`` §4a):

1. measured against set (:mod:`.setpoints`), run by run;
2. the equipment runs' physics (:mod:`.equipment_checks`), then the equipment losses (Eq. 37-38);
3. Eq. 39-42 per ``cvt`` run; the campaign's physics (:mod:`.physics`) over them; the run-level
   plausibility rules (:mod:`.plausibility`); outlier repeats;
4. the points, and each point against the campaign's loss surface (:mod:`.surface`).

Runs that fail are marked excluded in the runs table with the reason; campaign-level failures
are returned for the gate (:mod:`.gate`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from benchkit.reduce import equipment_checks
from benchkit.reduce.equipment import (
    ExpCurve,
    InputEquipmentLoss,
    OutputEquipmentLoss,
    fit_output_equipment,
    input_equipment_from_runs,
    no_input_equipment,
    paper_output_equipment,
)
from benchkit.reduce.grouping import group_rows
from benchkit.reduce.physics import campaign_failures
from benchkit.reduce.plausibility import NEGATIVE_LOSS, cvt_problems
from benchkit.reduce.points import POINT_KEYS, cvt_run_losses, outlier_bounds, point_id, point_table
from benchkit.reduce.reading import Campaign
from benchkit.reduce.schema import POINT_COLUMN_NAMES
from benchkit.reduce.setpoints import setpoint_problems
from benchkit.reduce.surface import HYPOTHESES, corrected_loss, surface_check


@dataclass
class Reduction:
    """The judged runs of a campaign, its points and what failed at campaign level."""

    runs: pd.DataFrame
    cvt_all: pd.DataFrame  # every cvt run that reached Eq. 39-42, plausible or not
    points: pd.DataFrame
    inp: InputEquipmentLoss
    out: OutputEquipmentLoss
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def exclude(runs: pd.DataFrame, files: pd.Series, reasons: pd.Series, flag: str | None = None) -> bool:
    """Mark the runs named in ``files`` whose reason is non-empty as excluded (in place); whether any was."""
    why = {f: r for f, r in zip(files.tolist(), reasons.tolist()) if r}
    if not why:
        return False
    hit = runs["file"].isin(why.keys()).to_numpy() & (runs["status"] == "used").to_numpy()
    if not hit.any():
        return False
    runs.loc[hit, "status"] = "excluded"
    runs.loc[hit, "reason"] = runs.loc[hit, "file"].map(why)
    if flag:
        runs.loc[hit, "flags"] = (runs.loc[hit, "flags"].fillna("") + "," + flag).str.strip(",")
    return True


def _flag_points(points: pd.DataFrame, runs: pd.DataFrame, flag: str) -> None:
    """Add ``flag`` to the points of ``runs`` (in place)."""
    if runs.empty:
        return
    ids = {point_id(*k) for k in runs[POINT_KEYS].itertuples(index=False)}
    hit = points["point_id"].isin(ids)
    points.loc[hit, "flags"] = (points.loc[hit, "flags"] + "," + flag).str.strip(",")


def _used(runs: pd.DataFrame, kind: str | None = None) -> pd.DataFrame:
    m = (runs["status"] == "used").to_numpy()
    return runs[m if kind is None else m & (runs["kind"] == kind).to_numpy()]


def _equipment(
    c: Campaign, runs: pd.DataFrame, ie: pd.DataFrame, oe: pd.DataFrame, red_warnings: list[str]
) -> tuple[InputEquipmentLoss, OutputEquipmentLoss]:
    """The equipment losses from the used equipment runs ``ie`` and ``oe`` of ``runs``, else from
    ``campaign.json`` or the paper."""
    inp = input_equipment_from_runs(ie) if len(ie) else no_input_equipment()
    if inp.source == "none" and not (runs["kind"] == "input_equipment").any():
        red_warnings.append("no input_equipment runs: the input-equipment loss is taken as 0 N·m")
    if len(oe):
        return inp, fit_output_equipment(oe, str(c.folder))
    spec = c.meta.output_equipment_loss
    if spec is not None:
        curves = (ExpCurve(spec.curves[0].a, spec.curves[0].b), ExpCurve(spec.curves[1].a, spec.curves[1].b))
        return inp, OutputEquipmentLoss(curves=curves, central=None, speed=spec.speed, source="campaign.json")
    return inp, paper_output_equipment()


def _outlier_reasons(cvt: pd.DataFrame, k: float, i0: float) -> np.ndarray:
    """Why each repeat is an outlier ("" where it is not), with the likely cause where a known error
    of one channel (:data:`~benchkit.reduce.surface.HYPOTHESES`) puts it back among its repeats."""
    med, limit = outlier_bounds(cvt, k)
    dev = (cvt["torque_loss_nm"] - med).abs().to_numpy()
    out = np.full(len(cvt), "", dtype=object)
    for j in np.flatnonzero(dev > limit.to_numpy()):
        run, m, lim = cvt.iloc[j], float(med.iloc[j]), float(limit.iloc[j])
        cause = next((h.name for h in HYPOTHESES if abs(corrected_loss(run, h, i0)[1] - m) <= lim), None)
        out[j] = (
            f"outlier repeat: torque loss {float(run['torque_loss_nm']):.3f} N·m against the point's median {m:.3f} "
            f"N·m (more than the outlier limit {lim:.3g} N·m)"
            + (f": likely cause: {cause}" if cause else "")
            + ": excluded from the statistics"
        )
    return out


def _points(c: Campaign, runs: pd.DataFrame, stats: pd.DataFrame, inp: InputEquipmentLoss) -> pd.DataFrame:
    cvt = runs[(runs["kind"] == "cvt").to_numpy()]
    planned = [len(g) for g in group_rows(*(cvt[k].to_numpy(float) for k in POINT_KEYS))]  # runs per point
    sizes, count = np.unique(planned, return_counts=True)
    expected = int(sizes[np.argmax(count)]) if len(planned) else 0  # the most common, the smallest of a tie
    if stats.empty:
        return pd.DataFrame(columns=POINT_COLUMN_NAMES)
    p = point_table(stats, c.id, expected, inp, c.meta.sensors, c.meta.final_drive_ratio)
    return p[POINT_COLUMN_NAMES]


def _surface(
    c: Campaign, runs: pd.DataFrame, stats: pd.DataFrame, inp, warnings: list[str]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Points checked against the loss surface: the runs of explained departures excluded and the
    points made again without them; unexplained ones flagged ``off_surface``."""
    points = _points(c, runs, stats, inp)
    if points.empty:
        return points, stats
    check = surface_check(points, c.meta.final_drive_ratio).set_index(points["point_id"])
    gone = check.index[check["decision"] == "exclude"]
    if len(gone):
        ids = pd.Series([point_id(*k) for k in stats[POINT_KEYS].itertuples(index=False)], index=stats.index)
        exclude(runs, stats["file"], ids.map(check["reason"]).where(ids.isin(gone), ""))
        stats = stats[~ids.isin(gone)]
        points = _points(c, runs, stats, inp)
    flagged = check[check["decision"] == "flag"]
    if len(flagged):
        more = f" (and {len(flagged) - 3} more)" if len(flagged) > 3 else ""
        warnings.append(
            f"{len(flagged)} point(s) kept and flagged off_surface: " + "; ".join(flagged["reason"][:3]) + more
        )
        hit = points["point_id"].isin(flagged.index)
        points.loc[hit, "flags"] = (points.loc[hit, "flags"] + ",off_surface").str.strip(",")
    return points, stats


def judge(c: Campaign, runs: pd.DataFrame, outlier_k: float) -> Reduction:
    """The checks of the module docstring on ``runs`` (marked in place); :class:`InputError` where an
    equipment curve cannot be fitted."""
    i0, sensors = c.meta.final_drive_ratio, c.meta.sensors
    u = u0 = _used(runs)
    off_set = setpoint_problems(u0)
    if exclude(runs, u0["file"], off_set):
        u = _used(runs)
    exclude(runs, u["file"], equipment_checks.run_problems(u, sensors, c.equipment_ranges))
    failures = equipment_checks.campaign_problems(runs)
    warnings: list[str] = []
    ie, oe = _used(runs, "input_equipment"), _used(runs, "output_equipment")
    inp, out = _equipment(c, runs, ie, oe, warnings)
    with np.errstate(all="ignore"):
        cvt_all = cvt_run_losses(_used(runs, "cvt"), i0, inp, out)
    bad = cvt_problems(cvt_all, i0, sensors)
    physical = cvt_all[(bad == "") | bad.str.startswith(NEGATIVE_LOSS)]
    failures += campaign_failures(physical, ie, oe, i0, c.min_incremental_efficiency)
    exclude(runs, cvt_all["file"], bad)
    cvt = cvt_all[bad == ""].copy()
    why = _outlier_reasons(cvt, outlier_k, i0) if len(cvt) else np.zeros(0, dtype=object)
    outlier = why != ""
    exclude(runs, cvt["file"], pd.Series(why, index=cvt.index), "outlier_repeat")
    points, _ = _surface(c, runs, cvt[~outlier], inp, warnings)
    if len(points):
        _flag_points(points, cvt[outlier], "outlier_repeat")
        implausible = set(u0.loc[(off_set != "").to_numpy(), "file"]) | set(cvt_all.loc[(bad != "").to_numpy(), "file"])
        if implausible:
            cvt_implausible = runs["file"].isin(implausible) & (runs["kind"] == "cvt")
            _flag_points(points, runs[cvt_implausible], "implausible_repeat")
    return Reduction(runs, cvt_all, points, inp, out, failures, warnings)
