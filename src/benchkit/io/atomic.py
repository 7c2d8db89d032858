"""Atomic output of one file: write to a temporary file beside the target, fsync, then rename.

A crash mid-write leaves either the old file or the new one, never half of one; readers
never see a partial file because the temporary name starts with ``.tmp-``. Outputs of several
files are committed as a set by :mod:`benchkit.io.fileset`.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: ``benchkit --help`` imports this module, not pandas
    import pandas as pd
    import pyarrow as pa

_UMASK = os.umask(0)
os.umask(_UMASK)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; outputs get the usual permissions
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write_bytes`); return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as benchkit's JSON (sorted keys, indented) to ``path`` atomically; return the path."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=json_default) + "\n")


def json_bytes(obj: Any) -> bytes:
    """``obj`` as the JSON benchkit writes (sorted keys, indented); NaN and inf are refused."""
    return (json.dumps(obj, indent=2, sort_keys=True, default=json_default, allow_nan=False) + "\n").encode("utf-8")


def parquet_bytes(table: "pa.Table | Any") -> bytes:
    """A pyarrow Table (or pandas DataFrame) as Parquet bytes, with data-page CRC checksums.

    Raises ValueError for a float column holding ±inf: no output table carries one (NaN is
    benchkit's "no value", e.g. a standard deviation of one repeat).
    """
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    if not isinstance(table, pa.Table):
        table = pa.Table.from_pandas(table, preserve_index=False)

    for name, col in zip(table.column_names, table.columns):
        if pa.types.is_floating(col.type) and col.null_count < len(col) and pc.any(pc.is_inf(col)).as_py():
            k = int(np.flatnonzero(np.isinf(col.to_numpy(zero_copy_only=False)))[0])
            raise ValueError(f"column {name!r} row {k + 1} is infinite: benchkit never writes a non-finite value")
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, write_page_checksum=True)
    return sink.getvalue().to_pybytes()


def finite_or_nan(df: "pd.DataFrame", rows: Any = None) -> "pd.DataFrame":
    """±inf in the float columns of ``df`` as NaN ("no value"), in place; returns ``df``.

    For the rows that claim no value (an excluded run, a failed variant): :func:`parquet_bytes`
    refuses ±inf, and NaN is what such a row holds. ``rows`` is a boolean mask; None: all rows.
    """
    import numpy as np
    import pandas as pd

    mask = np.ones(len(df), dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
    for c in df.columns:
        if pd.api.types.is_float_dtype(df[c]):
            hit = mask & np.isinf(df[c].to_numpy(dtype=float, na_value=np.nan))
            if hit.any():  # (a column without one is left as it is)
                df[c] = df[c].where(~hit, np.nan)
    return df


def atomic_write_parquet(path: str | Path, table: "pa.Table | Any") -> Path:
    """Write a pyarrow Table (or pandas DataFrame) as Parquet, atomically (:func:`parquet_bytes`)."""
    return atomic_write_bytes(path, parquet_bytes(table))


def output_error(path: str | Path, exc: OSError) -> str:
    """A one-line message for an output that could not be written (full disk, read-only, ...)."""
    import errno

    why = {
        errno.ENOSPC: "the disk is full",
        errno.EROFS: "the file system is read-only",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.EDQUOT: "the disk quota is exceeded",
    }.get(exc.errno or 0, exc.strerror or type(exc).__name__)
    return f"cannot write the outputs in {path}: {why} ({exc.strerror or exc})"


def json_default(o: Any) -> Any:
    """``json.dumps`` ``default=``: numpy numbers and arrays as Python ones, paths as strings."""
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_write_png(path: str | Path, fig, dpi: int = 100) -> Path:
    """Render a matplotlib figure to PNG in memory, write it atomically, and close the figure."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def staged_folder(folder: str | Path, *, overwrite: bool = False, what: str = "folder"):
    """:func:`benchkit.io.fileset.staged_folder`, the one commit of a new folder (kept here for
    the importers of benchkit before 0.2.0)."""
    from benchkit.io.fileset import staged_folder as staged

    return staged(folder, overwrite=overwrite, what=what)
