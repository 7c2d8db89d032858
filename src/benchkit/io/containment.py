"""Containment: every file an input folder names stays inside that folder; output names are safe.

A campaign's ``runs.csv``, a drum folder's ``tests.csv`` and a ``vehicle.json`` name files
relative to their folder. :func:`resolve_inside` refuses a name that is absolute, goes up with
``..`` or resolves (through a symlink, of the file or of a folder on its way) outside the
folder, before anything is read, so the refusal never quotes a byte of the file.
:func:`safe_output_name` turns a campaign id into a folder name that cannot leave ``--out``.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path, PurePosixPath, PureWindowsPath

from benchkit.io.errors import InputError

#: a campaign id used as an output folder name: letters, digits, ``._+-`` and inner spaces
_SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+\- ]{0,127}")


def resolve_inside(folder: str | Path, name: str, what: str, root: str | Path | None = None) -> Path:
    """``folder / name``, refused unless it stays inside ``folder``.

    Parameters
    ----------
    folder : str or Path
        The input folder (campaign, drum folder, the folder of ``vehicle.json``)
    name : str
        The file name as the listing gives it
    what : str
        Where the name comes from, for the message (``"runs.csv row 3"``)
    root : str or Path, optional
        ``folder`` already resolved (a campaign's runs share it: resolved once, not per file)

    Raises
    ------
    InputError
        naming the listing and the name, never the file's content.
    """
    if root is not None and _plain_name(name):  # the common case, without building a path per check
        parts = name.split("/")
        if ".." not in parts and _plain_inside(root, parts):
            return Path(folder, name)
    folder = Path(folder)
    if PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute() or PureWindowsPath(name).drive:
        raise InputError(
            folder,
            f"{what}: '{name}' is an absolute path; files must be named relative to the folder and lie inside it",
        )
    parts = re.split(r"[\\/]", name)
    if ".." in parts:
        raise InputError(folder, f"{what}: '{name}' goes up with '..'; files must lie inside the folder")
    path = folder / name
    root = Path(root) if root is not None else folder.resolve()
    if "\\" not in name and _plain_inside(root, parts):  # (a backslash: a separator on Windows only)
        return path
    try:
        real = path.resolve()
    except (OSError, RuntimeError):  # a symlink loop
        raise InputError(folder, f"{what}: '{name}' cannot be resolved (a symlink loop?)") from None
    if real != root and root not in real.parents:
        raise InputError(
            folder,
            f"{what}: '{name}' is a symlink (or under one) that leads outside the folder; files must lie inside it",
        )
    return path


def _plain_name(name: str) -> bool:
    """True for a name that is relative on every system and has no drive: it neither starts with
    a separator nor holds a backslash or a colon (then the checks by path parsing can be skipped)."""
    return bool(name) and name[0] != "/" and "\\" not in name and ":" not in name


def _plain_inside(root: str | Path, parts: list[str]) -> bool:
    """True when every component of the name exists under ``root`` and none is a symlink: then
    ``root / name`` is its real path, inside ``root`` (two ``lstat`` calls for ``runs/x.csv``, not
    one per component of the whole path). False: decide by resolving the whole path."""
    if any(p in ("", ".") for p in parts):
        return False
    p = str(root)
    for part in parts:
        p = os.path.join(p, part)
        try:
            if stat.S_ISLNK(os.lstat(p).st_mode):
                return False
        except OSError:
            return False
    return True


def safe_output_name(campaign_id: str, source: str | Path) -> str:
    """``campaign_id`` when it is safe as one folder name under the output root, else InputError.

    Safe: 1-128 characters, letters, digits, ``.``, ``_``, ``+``, ``-`` and spaces, starting
    with a letter or digit (so no ``..``, no ``/``, no absolute path, no hidden folder).
    """
    cid = str(campaign_id)
    if not _SAFE_ID.fullmatch(cid) or cid != cid.strip():
        raise InputError(
            source,
            f"key 'campaign': {cid!r} cannot name an output folder: use 1-128 letters, digits, "
            "'.', '_', '+', '-' or spaces, starting with a letter or digit (no '/', no '..')",
        )
    return cid
