"""Apache Parquet run logs (columns as in the contract, or mapped by ``channel_map``)."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from benchkit.io.errors import InputError
from benchkit.io.formats.base import LogFormat, first_line


def read_parquet(path: Path, data: bytes, source) -> pa.Table:
    """A Parquet run log's table, its page checksums verified (the arguments are
    :class:`~benchkit.io.formats.base.LogFormat`'s ``read``'s); :class:`InputError` naming the file."""
    try:
        return pq.read_table(pa.BufferReader(data), page_checksum_verification=True)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(path, f"unreadable Parquet file (truncated or corrupt?): {first_line(exc)}") from None


FORMAT = LogFormat("Parquet", (".parquet",), b"PAR1", read_parquet)
