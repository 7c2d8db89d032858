"""A set of files in one folder, switched from the old version to the new one as a unit.

The new files are written (each atomically, :mod:`benchkit.io.atomic`) into the hidden folder
``<folder>/.staging/``, the manifest last. Only a complete stage holds a manifest. The stage is
then moved into place file by file, the manifest last. A crash or a failed write before the
manifest is staged leaves the old set untouched (the stage is discarded by the next
:func:`settle`); a crash after it is rolled forward by the next :func:`settle`. Readers call
:func:`settle` (or :func:`read_consistent`, which settles where it can and checks the manifest's
hashes), so they see the old set or the new one, never a mix.

Other files and folders in ``folder`` (e.g. ``maps/``) are not touched.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from benchkit.io.atomic import _fsync_dir, atomic_write_bytes

STAGE = ".staging"


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def settle(folder: str | Path, manifest: str) -> str:
    """Finish or discard an interrupted commit in ``folder``.

    Returns ``"none"`` (nothing was pending), ``"rolled_back"`` (an incomplete stage was removed;
    the old set stands) or ``"rolled_forward"`` (a complete stage was moved into place).
    """
    folder = Path(folder)
    stage = folder / STAGE
    if not stage.is_dir():
        return "none"
    if not (stage / manifest).is_file():
        shutil.rmtree(stage)
        return "rolled_back"
    for p in sorted(stage.iterdir()):
        if p.name != manifest and not p.name.startswith(".tmp-"):
            os.replace(p, folder / p.name)
    os.replace(stage / manifest, folder / manifest)
    _fsync_dir(folder)
    shutil.rmtree(stage, ignore_errors=True)
    return "rolled_forward"


def commit(
    folder: str | Path, files: dict[str, bytes], manifest: str, make_manifest: Callable[[dict[str, str]], bytes]
) -> Path:
    """Write ``files`` and the manifest into ``folder`` as one set (module docstring).

    ``make_manifest`` gets ``{name: sha256}`` of the files and returns the manifest's bytes.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    settle(folder, manifest)
    stage = folder / STAGE
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir()
    for name, data in files.items():
        atomic_write_bytes(stage / name, data)
    atomic_write_bytes(stage / manifest, make_manifest({n: sha256(d) for n, d in files.items()}))
    settle(folder, manifest)
    return folder / manifest


def read_consistent(folder: str | Path, manifest: str, hashes: dict[str, str]) -> dict | None:
    """The manifest of ``folder``'s set after settling, or None when no consistent set is there.

    ``hashes`` maps each file of the set to the manifest key holding its sha256. A pending
    commit that cannot be settled (read-only folder) and any hash mismatch give None.
    """
    folder = Path(folder)
    try:
        settle(folder, manifest)
    except OSError:
        pass
    if (folder / STAGE).exists() or not (folder / manifest).is_file():
        return None
    try:
        meta = json.loads((folder / manifest).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict):
        return None
    for name, key in hashes.items():
        p = folder / name
        try:
            if not p.is_file() or sha256(p.read_bytes()) != meta.get(key):
                return None
        except OSError:
            return None
    return meta
