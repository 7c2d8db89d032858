"""Orchestrator of `benchkit reduce`: campaign folder in, points/runs tables and summary out.

Pure functions do the work (``runs``, ``equipment``, ``points``); this module wires them,
reads runs in parallel, and writes the outputs atomically, ``reduction.json`` last (it
records the hashes of the tables it belongs to, so a reader can tell a complete reduction).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import sys
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit import __version__
from benchkit.io.atomic import atomic_write_json, atomic_write_parquet
from benchkit.io.campaign_meta import CampaignMeta, read_campaign_meta
from benchkit.io.channel_map import log_source
from benchkit.io.errors import InputError
from benchkit.io.run_index import read_run_index
from benchkit.reduce.equipment import (
    ExpCurve,
    OutputEquipmentLoss,
    fit_output_equipment,
    input_equipment_from_runs,
    no_input_equipment,
    paper_output_equipment,
)
from benchkit.reduce.points import (
    POINT_KEYS,
    cvt_run_losses,
    flag_outliers,
    point_table,
)
from benchkit.reduce.runs import SUMMARY_FIELDS, RunJob, summarise_run
from benchkit.reduce.schema import (
    POINT_COLUMN_NAMES,
    POINTS_SCHEMA_VERSION,
    RUN_COLUMN_NAMES,
)
from benchkit.reduce.steady import SteadyRule


@dataclass(frozen=True)
class ReduceSettings:
    """Settings of a reduction. All but ``workers`` and ``progress`` enter the settings hash."""

    steady: SteadyRule = field(default_factory=SteadyRule)
    outlier_k: float = 6.0  # pooled standard deviations from the point median that flag a repeat
    workers: int = 0  # 0: one per core; 1: in-process
    progress: bool = False  # a progress bar on stderr

    def hashed(self) -> dict:
        d = asdict(self)
        d.pop("workers")
        d.pop("progress")
        return d

    def sha256(self) -> str:
        return hashlib.sha256(json.dumps(self.hashed(), sort_keys=True).encode()).hexdigest()


@dataclass
class CampaignResult:
    """What one campaign's reduction did (the stage's result type)."""

    campaign: str
    folder: str
    out_dir: str | None = None
    error: str | None = None
    n_runs_listed: int = 0
    n_used: int = 0
    n_excluded: int = 0
    n_points: int = 0
    excluded: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    flag_counts: dict[str, int] = field(default_factory=dict)
    coverage: dict = field(default_factory=dict)
    output_equipment_source: str | None = None
    raw_sha256: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def find_campaigns(root: Path) -> list[Path]:
    """A campaign folder is one with ``runs.csv`` or ``campaign.json``; ``root`` may be one."""
    root = Path(root)
    if (root / "runs.csv").exists() or (root / "campaign.json").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def _executor(workers: int, n_jobs: int) -> Executor | None:
    w = workers or os.cpu_count() or 1
    if w <= 1 or n_jobs < 64:  # small campaigns: process start-up costs more than it saves
        return None
    return ProcessPoolExecutor(max_workers=w, mp_context=mp.get_context("fork" if sys.platform != "win32" else "spawn"))


def _summaries(jobs: list[RunJob], workers: int, progress: bool = False, label: str = "") -> pd.DataFrame:
    ex = _executor(workers, len(jobs))
    if ex is None:
        it = map(summarise_run, jobs)
    else:
        chunk = max(1, min(256, len(jobs) // (8 * (workers or os.cpu_count() or 1))))
        it = ex.map(summarise_run, jobs, chunksize=chunk)
    try:
        if progress:
            from rich.progress import track

            it = track(it, total=len(jobs), description=f"reducing {label}", console=_stderr_console(), transient=True)
        return pd.DataFrame.from_records(list(it), columns=SUMMARY_FIELDS)
    finally:
        if ex is not None:
            ex.shutdown()


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True)


def _refuse_duplicates(rows: pd.DataFrame) -> tuple[pd.DataFrame, list[dict]]:
    refused = []
    keys = ["kind", "ratio", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "repeat"]
    first_of: dict = {}
    keep = []
    files: dict[str, int] = {}
    for rec in rows.to_dict("records"):
        key = tuple("" if (isinstance(rec[k], float) and np.isnan(rec[k])) else rec[k] for k in keys)
        if rec["file"] in files:
            refused.append({"file": rec["file"], "reason": f"runs.csv row {rec['row']}: the same file is already "
                                                           f"listed in row {files[rec['file']]}"})
            keep.append(False)
        elif key in first_of:
            refused.append({"file": rec["file"], "reason": f"runs.csv row {rec['row']}: duplicate repeat {rec['repeat']} "
                                                           f"of the point in row {first_of[key]}; the first is used"})
            keep.append(False)
        else:
            first_of[key] = rec["row"]
            files[rec["file"]] = rec["row"]
            keep.append(True)
    return rows[np.array(keep, dtype=bool)] if len(rows) else rows, refused


def _output_equipment(meta: CampaignMeta, oe_runs: pd.DataFrame, folder: Path) -> OutputEquipmentLoss:
    if len(oe_runs):
        return fit_output_equipment(oe_runs, str(folder))
    if meta.output_equipment_loss is not None:
        c = meta.output_equipment_loss.curves
        return OutputEquipmentLoss(curves=(ExpCurve(c[0].a, c[0].b), ExpCurve(c[1].a, c[1].b)), central=None,
                                   speed=meta.output_equipment_loss.speed, source="campaign.json")
    return paper_output_equipment()


def _raw_hash(folder: Path, run_hashes: pd.DataFrame) -> str:
    h = hashlib.sha256()
    for name in ("campaign.json", "runs.csv"):
        p = folder / name
        h.update(name.encode() + b"\0" + hashlib.sha256(p.read_bytes()).hexdigest().encode() + b"\n")
    for f, s in sorted(zip(run_hashes["file"], run_hashes["sha256"])):
        h.update(f"{f}\0{s}\n".encode())
    return h.hexdigest()


def _coverage(points: pd.DataFrame) -> dict:
    if points.empty:
        return {"grid_points": 0, "present": 0, "missing": []}
    r, s, t = (np.sort(points[c].unique()) for c in POINT_KEYS)
    have = set(map(tuple, points[POINT_KEYS].to_numpy()))
    missing = [f"r{a:.3f}_n{b:.0f}_t{c:03.0f}" for a in r for b in s for c in t if (a, b, c) not in have]
    return {"ratios": r.tolist(), "speeds_rpm": s.tolist(), "torques_nm": t.tolist(),
            "grid_points": len(r) * len(s) * len(t), "present": len(have), "missing": missing}


def reduce_campaign(folder: str | Path, out_root: str | Path, settings: ReduceSettings = ReduceSettings()) -> CampaignResult:
    """Reduce one campaign folder; bad input is reported in the result, never raised."""
    folder = Path(folder)
    res = CampaignResult(campaign=folder.name, folder=str(folder))
    try:
        meta = read_campaign_meta(folder)
        res.campaign = meta.campaign
        source = log_source(meta.model_extra, folder / "campaign.json")
        index = read_run_index(folder)
    except InputError as exc:
        res.error = str(exc)
        return res
    res.n_runs_listed = len(index.rows) + len(index.refused)
    rows, dup_refused = _refuse_duplicates(index.rows)
    refused = [{"file": r["file"], "reason": r["reason"]} for r in index.refused.to_dict("records")] + dup_refused
    listed = set(index.rows["file"])
    runs_dir = folder / "runs"
    if runs_dir.is_dir():
        unlisted = sorted(str(p.relative_to(folder)) for p in runs_dir.rglob("*") if p.is_file()
                          and not p.name.startswith(".") and str(p.relative_to(folder)) not in listed)
        if unlisted:
            res.warnings.append(f"{len(unlisted)} file(s) under runs/ are not listed in runs.csv and were not read: "
                                + ", ".join(unlisted[:5]) + (" ..." if len(unlisted) > 5 else ""))
    jobs = [RunJob(str(folder), f, k, meta.sample_rate_hz, meta.run_duration_s, meta.oil_temp_setpoint_c,
                   meta.oil_temp_tolerance_c, settings.steady, source) for f, k in zip(rows["file"], rows["kind"])]
    summ = _summaries(jobs, settings.workers, settings.progress, meta.campaign)
    runs = rows.reset_index(drop=True).rename(columns={"ratio": "ratio_nominal", "input_speed_rpm": "input_speed_set_rpm",
                                                       "input_torque_nm": "input_torque_set_nm",
                                                       "output_speed_rpm": "output_speed_set_rpm"})
    runs = pd.concat([runs, summ.drop(columns="file")], axis=1) if len(runs) else runs.assign(status=[], reason=[])
    used = runs["status"] == "used"
    try:
        ie = runs[used & (runs["kind"] == "input_equipment")]
        inp = input_equipment_from_runs(ie) if len(ie) else no_input_equipment()
        if inp.source == "none":
            res.warnings.append("no input_equipment runs: the input-equipment loss is taken as 0 N·m")
        out = _output_equipment(meta, runs[used & (runs["kind"] == "output_equipment")], folder)
    except InputError as exc:
        res.error = str(exc)
        return res
    res.output_equipment_source = out.source
    cvt = cvt_run_losses(runs[used & (runs["kind"] == "cvt")], meta.final_drive_ratio, inp, out)
    cvt["outlier"] = flag_outliers(cvt, settings.outlier_k) if len(cvt) else []
    planned = runs[runs["kind"] == "cvt"].groupby(["ratio_nominal", "input_speed_set_rpm", "input_torque_set_nm"]).size()
    expected = int(planned.mode().iloc[0]) if len(planned) else 0
    points = point_table(cvt, meta.campaign, expected, inp, meta.sensors, meta.final_drive_ratio) if len(cvt) else \
        pd.DataFrame(columns=POINT_COLUMN_NAMES)
    points = points[POINT_COLUMN_NAMES]
    # run table: add Eq. 39-42 columns to the cvt runs, outlier flags, excluded runs with reasons
    runs = runs.merge(cvt[["file", "ratio_measured", "torque_loss_nm", "torque_loss_lower_nm", "torque_loss_upper_nm",
                           "efficiency", "outlier"]], on="file", how="left")
    out_flag = runs["outlier"].eq(True)
    runs.loc[out_flag, "flags"] = (runs.loc[out_flag, "flags"].fillna("") + ",outlier_repeat").str.strip(",")
    runs["campaign"] = meta.campaign
    refused_df = pd.DataFrame([{"campaign": meta.campaign, "file": r["file"], "status": "excluded",
                                "reason": r["reason"], "kind": ""} for r in refused])
    runs = pd.concat([runs, refused_df], ignore_index=True) if len(refused_df) else runs
    runs = runs.reindex(columns=RUN_COLUMN_NAMES)
    for c in ("n_samples", "repeat"):
        runs[c] = runs[c].astype("Int64")
    for c in ("flags", "reason", "sha256", "kind"):
        runs[c] = runs[c].fillna("").astype(str)
    excl = runs[runs["status"] == "excluded"]
    res.excluded = excl[["file", "reason"]].to_dict("records")
    res.n_excluded, res.n_used = len(excl), int((runs["status"] == "used").sum())
    res.n_points = len(points)
    res.coverage = _coverage(points)
    res.flag_counts = {f: int(points["flags"].str.split(",").apply(lambda x, f=f: f in x).sum())
                       for f in sorted({f for s in points["flags"] for f in s.split(",") if f})}
    res.raw_sha256 = _raw_hash(folder, runs[runs["sha256"] != ""])
    out_dir = Path(out_root) / meta.campaign
    points_path = atomic_write_parquet(out_dir / "points.parquet", points)
    runs_path = atomic_write_parquet(out_dir / "runs.parquet", runs)
    atomic_write_json(out_dir / "reduction.json", {
        "campaign": meta.campaign, "transmission": meta.transmission, "benchkit_version": __version__,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "points_schema_version": POINTS_SCHEMA_VERSION, "raw_folder": str(folder), "raw_sha256": res.raw_sha256,
        "settings": settings.hashed(), "settings_sha256": settings.sha256(), "final_drive_ratio": meta.final_drive_ratio,
        "oil_temp_setpoint_c": meta.oil_temp_setpoint_c, "oil_temp_tolerance_c": meta.oil_temp_tolerance_c,
        "output_equipment": out.to_dict(), "input_equipment": inp.to_dict(),
        "points_sha256": hashlib.sha256(points_path.read_bytes()).hexdigest(),
        "runs_sha256": hashlib.sha256(runs_path.read_bytes()).hexdigest(),
        "summary": {k: v for k, v in res.to_dict().items() if k not in ("excluded",)},
        "excluded": res.excluded,
    })
    res.out_dir = str(out_dir)
    return res


def reduce_tree(root: str | Path, out_root: str | Path, settings: ReduceSettings = ReduceSettings()) -> list[CampaignResult]:
    """Reduce every campaign folder under ``root`` (or ``root`` itself if it is one)."""
    root = Path(root)
    if not root.is_dir():
        return [CampaignResult(campaign=root.name, folder=str(root), error=f"{root}: not a folder")]
    return [reduce_campaign(f, out_root, settings) for f in find_campaigns(root)]
