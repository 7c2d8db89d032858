"""The result store: finished variants, content-addressed, so that a re-run resumes.

A variant's key (:func:`variant_key`) is the sha256 of everything its result depends on: the
base digest (car files, map content, benchkit version and the model's source code), the
cycle's content, the driver mode, the time step and the variant's parameters. Finished rows are
written as one Parquet file per write, atomically (``sweep.run`` writes at most every 2 s and
when the run ends or is interrupted); failed variants are not stored and are tried again.
Any number of sweeps may share a store: equal keys are equal results. The files carry page
checksums, verified on read: a file changed on disk is a clear error naming it, never results.
"""

from __future__ import annotations

import hashlib
import json
import secrets
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.atomic import atomic_write_parquet
from benchkit.io.errors import InputError
from benchkit.io.parquet import read_parquet
from benchkit.sim.cycles import Cycle
from benchkit.sweep.task import VALUE_COLUMNS, nonfinite, nonfinite_named


def cycle_digest(cycle: Cycle) -> str:
    """sha256 of the cycle's name, time, speed and grade arrays."""
    h = hashlib.sha256(cycle.name.encode())
    for a in (cycle.time_s, cycle.speed_kmh, cycle.grade):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def variant_key(base_digest: str, cycle_sha: str, mode: str, dt_s: float, params: dict) -> str:
    """The content address of one variant on one cycle (parameters with their effective values)."""
    doc = {
        "base": base_digest,
        "cycle": cycle_sha,
        "mode": mode,
        "dt_s": repr(float(dt_s)),
        "params": {k: (repr(float(v)) if not isinstance(v, str) else v) for k, v in sorted(params.items())},
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


class ResultStore:
    """Finished variant rows under ``folder`` (``chunk-*.parquet``)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def load(self) -> dict[str, dict]:
        """Every stored row by variant key.

        Raises :class:`InputError` naming a file that is corrupt (a page checksum does not
        match), not a store file, or holding a row that is not a result (an error, a non-finite
        value): writes are atomic and only results are stored, so such a file was changed on
        disk; the message says to delete it, after which its variants are computed again.
        """
        rows: dict[str, dict] = {}
        for f in sorted(self.folder.glob("chunk-*.parquet")):
            advice = (
                f"delete this file and run the same command again (its variants are computed again; "
                f"the other stored results in {self.folder} are kept)"
            )
            df = read_parquet(f, if_broken=advice)
            if "variant_key" not in df.columns or "error" not in df.columns:
                raise InputError(f, f"not a sweep result-store file (no variant_key or error column): {advice}")
            values = [c for c in VALUE_COLUMNS if c in df.columns]  # a store may outlive a schema
            bad = nonfinite(df, values).any(axis=1) | (df["error"] != "").to_numpy()
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                why = (
                    f"a non-finite {nonfinite_named(df, k, values)}"
                    if df["error"].iloc[k] == ""
                    else f"the error {df['error'].iloc[k]!r}"
                )
                raise InputError(
                    f,
                    f"stored row {k + 1} (variant key {str(df['variant_key'].iloc[k])[:12]}) has {why}, "
                    f"but the store holds only results: {advice}",
                )
            for rec in df.to_dict("records"):
                rows[rec["variant_key"]] = rec
        return rows

    def put(self, rows: list[dict]) -> Path | None:
        """Store the successful rows of one finished task; returns the file written (None if none).
        Only results are stored: a row with an error or a non-finite value is tried again."""
        ok = pd.DataFrame([r for r in rows if not r["error"]])
        if len(ok):
            ok = ok[~nonfinite(ok).any(axis=1)]
        if not len(ok):
            return None
        name = hashlib.sha256("".join(sorted(ok["variant_key"])).encode()).hexdigest()[:24]
        path = self.folder / f"chunk-{name}-{secrets.token_hex(4)}.parquet"
        return atomic_write_parquet(path, ok)
