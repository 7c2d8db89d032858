"""The result store: finished variants, content-addressed, so that a re-run resumes.

A variant's key (:func:`variant_key`) is the sha256 of everything its result depends on: the
base digest (car files, map content, benchkit version and the model's source code), the
cycle's content, the driver mode, the time step and the variant's parameters. Finished rows are
written as one Parquet file per write, atomically (``sweep.run`` writes at most every 2 s and
when the run ends or is interrupted); failed variants are not stored and are tried again.
Any number of sweeps may share a store: equal keys are equal results.
"""

from __future__ import annotations

import hashlib
import json
import secrets
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.atomic import atomic_write_parquet
from benchkit.sim.cycles import Cycle


def cycle_digest(cycle: Cycle) -> str:
    """sha256 of the cycle's name, time, speed and grade arrays."""
    h = hashlib.sha256(cycle.name.encode())
    for a in (cycle.time_s, cycle.speed_kmh, cycle.grade):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def variant_key(base_digest: str, cycle_sha: str, mode: str, dt_s: float, params: dict) -> str:
    """The content address of one variant on one cycle (parameters with their effective values)."""
    doc = {"base": base_digest, "cycle": cycle_sha, "mode": mode, "dt_s": repr(float(dt_s)),
           "params": {k: (repr(float(v)) if not isinstance(v, str) else v) for k, v in sorted(params.items())}}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


class ResultStore:
    """Finished variant rows under ``folder`` (``chunk-*.parquet``)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def load(self) -> dict[str, dict]:
        """Every stored row by variant key. An unreadable file is skipped (it is never a result
        file: writes are atomic), and its rows are simply computed again."""
        rows: dict[str, dict] = {}
        for f in sorted(self.folder.glob("chunk-*.parquet")):
            try:
                df = pd.read_parquet(f)
            except (OSError, ValueError):
                continue
            for rec in df.to_dict("records"):
                rows[rec["variant_key"]] = rec
        return rows

    def put(self, rows: list[dict]) -> Path | None:
        """Store the successful rows of one finished task; returns the file written (None if none)."""
        ok = [r for r in rows if not r["error"]]
        if not ok:
            return None
        name = hashlib.sha256("".join(sorted(r["variant_key"] for r in ok)).encode()).hexdigest()[:24]
        path = self.folder / f"chunk-{name}-{secrets.token_hex(4)}.parquet"
        return atomic_write_parquet(path, pd.DataFrame(ok))
