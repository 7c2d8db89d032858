"""Extensions are kept as versioned, content-addressed artefacts with their provenance.

``<processed>/diagnosis/<drum folder>/extensions/vNNNN.json``: the cause, the registered
extension's name and fitted parameters, every named cause's extension applied with it
(``extensions``: cause, parameters, cause-test statistics), the training and held-out tests, the
cause test's statistics, and what it was fitted on (the drum folder's content hash, the map's version and
content hash, benchkit's version). A version is never overwritten; the same content again
writes nothing.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from benchkit.io.atomic import atomic_write_json

_V = re.compile(r"^v(\d{4})\.json$")


def versions(folder: Path) -> list[Path]:
    """The version files ``vNNNN.json`` of ``folder``, oldest first.

    Parameters
    ----------
    folder : Path
        A folder of saved extension versions (:func:`save_extension`).

    Returns
    -------
    list of Path
        The version files in number order; empty when the folder does not exist.
    """
    return sorted(p for p in folder.glob("v*.json") if _V.match(p.name)) if folder.is_dir() else []


def _number(path: Path) -> int:
    """The version number of a file :func:`versions` listed (``v0007.json`` -> 7)."""
    m = _V.match(path.name)
    if m is None:
        raise ValueError(f"{path.name} is not a version file vNNNN.json")
    return int(m.group(1))


def save_extension(folder: str | Path, record: dict) -> tuple[Path, bool]:
    """Write ``record`` as the next version unless the latest has the same content hash."""
    folder = Path(folder)
    body = json.dumps(record, sort_keys=True, default=str)
    digest = hashlib.sha256(body.encode()).hexdigest()
    existing = versions(folder)
    if existing and json.loads(existing[-1].read_text()).get("content_sha256") == digest:
        return existing[-1], False
    n = _number(existing[-1]) + 1 if existing else 1
    path = folder / f"v{n:04d}.json"
    atomic_write_json(path, {**json.loads(body), "version": f"v{n:04d}", "content_sha256": digest})
    return path, True
