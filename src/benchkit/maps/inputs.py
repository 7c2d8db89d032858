"""What the maps stage reads: ``processed/<campaign>/points.parquet`` and ``reduction.json``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pandas as pd

from benchkit.io.errors import InputError
from benchkit.io.parquet import read_parquet

POINTS_FILE = "points.parquet"
REDUCTION_FILE = "reduction.json"

#: reduction.json keys the artefact records (and, for the hashes, needs).
REQUIRED_REDUCTION_KEYS = ("raw_sha256", "settings_sha256")


def read_points(path: str | Path) -> pd.DataFrame:
    """Read a reduced points table; :class:`InputError` when missing or unreadable."""
    root = Path(path).parent.parent  # <processed>/<campaign>/points.parquet
    return read_parquet(path, f"no points table (run `benchkit reduce <campaign folder> --out {root}` first)")


def read_reduction(path: str | Path) -> dict:
    """Read ``reduction.json``; :class:`InputError` when missing, not JSON or without hashes."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no reduction.json beside the points table")
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(path, f"not readable JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise InputError(path, "expected a JSON object")
    missing = [k for k in REQUIRED_REDUCTION_KEYS if not isinstance(meta.get(k), str)]
    if missing:
        raise InputError(path, f"missing keys {', '.join(missing)} (hex strings)")
    return meta


def find_campaigns(processed_root: str | Path) -> list[str]:
    """Campaign folders under ``processed_root`` that hold a points table, sorted."""
    root = Path(processed_root)
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / POINTS_FILE).is_file())


def raw_tree_sha256(folder: str | Path) -> str:
    """sha256 over the sorted relative paths and contents of every file under ``folder``."""
    folder = Path(folder)
    h = hashlib.sha256()
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        rel = p.relative_to(folder).as_posix()
        if any(part.startswith(".") for part in rel.split("/")):
            continue
        h.update(rel.encode("utf-8") + b"\0")
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()
