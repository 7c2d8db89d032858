"""Run-log formats behind :func:`benchkit.io.run_log.read_table`, chosen by content and extension.

:data:`FORMATS` is the registry. A file that starts with a binary format's signature is read as
that format whatever its name; otherwise the extension decides, and a binary format's extension
on a file without its signature is a damaged file. Add a format by appending a
:class:`~benchkit.io.formats.base.LogFormat` here.
"""

from __future__ import annotations

from pathlib import Path

from benchkit.io.errors import InputError
from benchkit.io.formats import csv_dialect, mdf, parquet, tdms
from benchkit.io.formats.base import LogFormat, RawLog, Series, TimedLog

FORMATS: tuple[LogFormat, ...] = (mdf.FORMAT, tdms.FORMAT, parquet.FORMAT, csv_dialect.FORMAT)


def choose_format(path: Path, data: bytes) -> LogFormat:
    """The format of a run log from its first bytes, else its extension; :class:`InputError` if none."""
    for fmt in FORMATS:
        if fmt.signature is not None and data.startswith(fmt.signature):
            return fmt
    suffix = path.suffix.lower()
    for fmt in FORMATS:
        if suffix in fmt.extensions:
            if fmt.signature is not None:
                raise InputError(
                    path,
                    f"unreadable {fmt.name} file (truncated or corrupt?): it does not start "
                    f"with the {fmt.name} signature",
                )
            return fmt
    known = ", ".join(e for f in FORMATS for e in f.extensions)
    raise InputError(path, f"unsupported file type '{suffix}': expected one of {known}")


__all__ = ["FORMATS", "LogFormat", "RawLog", "Series", "TimedLog", "choose_format"]
