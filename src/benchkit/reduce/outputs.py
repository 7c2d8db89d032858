"""The tables and the manifest of one reduction, and their commit as one set (``docs/reduction.md`` §7).

``runs.parquet`` holds every listed run (the excluded ones with their reason, plus the refused
``runs.csv`` rows); ``reduction.json`` the settings and their hash, the hash of the raw inputs,
the equipment curves used, the summary and the sha256 of both tables. The three files are
written into a stage and moved into place, ``reduction.json`` last (:mod:`benchkit.io.fileset`).
"""

from __future__ import annotations

import hashlib
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit import __version__
from benchkit.io.atomic import finite_or_nan, json_bytes, output_error, parquet_bytes
from benchkit.io.fileset import commit
from benchkit.reduce.points import POINT_KEYS
from benchkit.reduce.schema import POINTS_SCHEMA_VERSION, RUN_COLUMN_NAMES

#: the files of one reduction and the reduction.json key holding each one's sha256
REDUCTION_SET = {"points.parquet": "points_sha256", "runs.parquet": "runs_sha256"}
#: the Eq. 39-42 columns of a cvt run that runs.parquet shows (the implausible ones show why)
_RUN_RESULT_COLUMNS = ["file", "ratio_measured", "torque_loss_nm", "torque_loss_lower_nm", "torque_loss_upper_nm",
                       "efficiency"]  # fmt: skip


def runs_table(runs: pd.DataFrame, cvt_all: pd.DataFrame, refused: list[dict], campaign: str) -> pd.DataFrame:
    """``runs.parquet``: every listed run with its status and reason, then the refused rows of ``runs.csv``."""
    runs = runs.drop(columns=[c for c in _RUN_RESULT_COLUMNS[1:] if c in runs.columns])
    runs = runs.merge(cvt_all.reindex(columns=_RUN_RESULT_COLUMNS), on="file", how="left")
    runs["campaign"] = campaign
    if refused:
        extra = [{"campaign": campaign, "file": r["file"], "status": "excluded", "reason": r["reason"], "kind": ""}
                 for r in refused]  # fmt: skip
        runs = pd.concat([runs, pd.DataFrame(extra)], ignore_index=True) if len(runs) else pd.DataFrame(extra)
    runs = finite_or_nan(runs.reindex(columns=RUN_COLUMN_NAMES))
    for c in ("n_samples", "repeat"):
        runs[c] = runs[c].astype("Int64")
    for c in ("flags", "reason", "sha256", "kind", "status"):
        runs[c] = runs[c].astype(object).fillna("").astype(str)
    return runs


def coverage(points: pd.DataFrame) -> dict:
    """Which grid points (ratio x speed x torque of the points present) the points table covers."""
    if points.empty:
        return {"grid_points": 0, "present": 0, "missing": []}
    r, s, t = (np.sort(points[c].unique()) for c in POINT_KEYS)
    have = set(map(tuple, points[POINT_KEYS].to_numpy()))
    missing = [f"r{a:.3f}_n{b:.0f}_t{c:03.0f}" for a in r for b in s for c in t if (a, b, c) not in have]
    return {
        "ratios": r.tolist(),
        "speeds_rpm": s.tolist(),
        "torques_nm": t.tolist(),
        "grid_points": len(r) * len(s) * len(t),
        "present": len(have),
        "missing": missing,
    }


def flag_counts(points: pd.DataFrame) -> dict[str, int]:
    """How many points carry each flag."""
    names = sorted({f for s in points["flags"] for f in s.split(",") if f})
    return {f: int(points["flags"].str.split(",").apply(lambda x, f=f: f in x).sum()) for f in names}


def raw_hash(folder: Path, runs: pd.DataFrame) -> str:
    """sha256 over ``campaign.json``, ``runs.csv`` and each read run file's hash (``runs``' ``sha256``)."""
    h = hashlib.sha256()
    for name in ("campaign.json", "runs.csv"):
        p = folder / name
        h.update(name.encode() + b"\0" + hashlib.sha256(p.read_bytes()).hexdigest().encode() + b"\n")
    for f, s in sorted(zip(runs["file"].tolist(), runs["sha256"].tolist())):
        if s:  # a run that was read
            h.update(f"{f}\0{s}\n".encode())
    return h.hexdigest()


def write_outputs(out_dir: Path, header: dict, summary: dict, points: pd.DataFrame, runs: pd.DataFrame) -> str | None:
    """Commit the set into ``out_dir``; the error (nothing or the old set left) or None.

    ``header``: reduction.json's keys besides the hashes, the summary and the excluded runs.
    """
    header = {
        **header,
        "benchkit_version": __version__,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "points_schema_version": POINTS_SCHEMA_VERSION,
    }

    def manifest(h: dict[str, str]) -> bytes:
        return json_bytes(
            {
                **header,
                "points_sha256": h["points.parquet"],
                "runs_sha256": h["runs.parquet"],
                "summary": {k: v for k, v in summary.items() if k != "excluded"},
                "excluded": summary["excluded"],
            }
        )

    try:
        commit(
            out_dir,
            {"points.parquet": parquet_bytes(points), "runs.parquet": parquet_bytes(runs)},
            "reduction.json",
            manifest,
        )
    except OSError as exc:
        return output_error(out_dir, exc) + "; the previous outputs, if any, are kept (or completed by the next run)"
    except ValueError as exc:  # parquet_bytes refuses a non-finite value: a bug guard, never silent
        return f"nothing written: {exc}"
    return None
