"""ASAM MDF4 (and MDF3) run logs, read with asammdf.

Each channel comes with its channel group's master (time) channel and the unit the file states.
A channel is found by name; where the name occurs in several channel groups, ``group`` in the
channel map picks the group by its acquisition name (or comment).
"""

from __future__ import annotations

import gc
import io
from pathlib import Path

import numpy as np

from benchkit.io.errors import InputError
from benchkit.io.formats.base import LogFormat, Series, first_line, quiet_library

SIGNATURE = b"MDF     "


class MdfLog:
    """A read MDF file (see :class:`~benchkit.io.formats.base.TimedLog`)."""

    def __init__(self, path: Path, mdf):
        self.path = path
        self.mdf = mdf

    def names(self) -> list[str]:
        masters = self.mdf.masters_db
        return sorted(n for n, occ in self.mdf.channels_db.items() if any(masters.get(g) != c for g, c in occ))

    def close(self) -> None:
        self.mdf.close()

    def _group_name(self, g: int) -> set[str]:
        cg = self.mdf.groups[g].channel_group
        return {str(x).strip() for x in (getattr(cg, "acq_name", ""), getattr(cg, "comment", "")) if x}

    def _locate(self, name: str, group: str | None) -> tuple[int, int] | None:
        occ = list(self.mdf.channels_db.get(name, ()))
        if group is not None:
            groups = [g for g in range(len(self.mdf.groups)) if group in self._group_name(g)]
            if not groups:
                found = sorted({n for g in range(len(self.mdf.groups)) for n in self._group_name(g)})
                raise InputError(
                    self.path,
                    f"channel group '{group}' (channel_map in campaign.json) is not in "
                    f"the file; channel groups: {found or 'none named'}",
                    channel=name,
                )
            occ = [(g, c) for g, c in occ if g in groups]
        if not occ:
            return None
        if len(occ) > 1:
            raise InputError(
                self.path,
                f"channel '{name}' is in {len(occ)} channel groups; name the group with "
                '"group" in campaign.json\'s channel_map',
                channel=name,
            )
        return occ[0]

    def get(self, name: str, group: str | None) -> Series | None:
        return self.get_many([(name, group)])[0]

    def get_many(self, requests: list[tuple[str, str | None]]) -> list[Series | None]:
        """Several channels in one pass over the file (asammdf's ``select``)."""
        where = [self._locate(n, g) for n, g in requests]
        wanted = [(n, *w) for (n, _), w in zip(requests, where) if w is not None]
        try:
            with quiet_library("asammdf", "asammdf"):
                signals = iter(self.mdf.select(wanted, validate=False)) if wanted else iter(())
        except Exception as exc:  # asammdf raises many types for damaged data blocks
            raise InputError(
                self.path,
                f"unreadable MDF channel data (truncated or corrupt?): {first_line(exc)}",
                channel=wanted[0][0],
            ) from None
        out: list[Series | None] = []
        for (name, _), w in zip(requests, where):
            if w is None:
                out.append(None)
                continue
            sig = next(signals)
            values = np.asarray(sig.samples)
            if values.dtype.kind not in "fiub":
                raise InputError(self.path, f"channel holds {values.dtype} values, expected numbers", channel=name)
            if values.ndim != 1:
                raise InputError(
                    self.path,
                    f"channel holds an array of {values.shape[1:]} values per sample, expected one number",
                    channel=name,
                )
            out.append(
                Series(
                    np.asarray(sig.timestamps, dtype=np.float64),
                    values.astype(np.float64, copy=False),
                    (sig.unit or "").strip() or None,
                )
            )
        return out


def read_mdf(path: Path, data: bytes, source) -> MdfLog:
    """An MDF4 file's channel groups, read by asammdf (the arguments are
    :class:`~benchkit.io.formats.base.LogFormat`'s ``read``'s); :class:`InputError` naming the file."""
    from asammdf import MDF

    stream = io.BytesIO(data)
    with quiet_library("asammdf", "asammdf"):
        try:
            return MdfLog(path, MDF(stream))
        except Exception as exc:  # asammdf raises many types (struct, value, MdfException) for a bad file
            # asammdf names the stream by its repr, a memory address: the same file, another reason each run
            problem = first_line(exc).replace(f"'{stream!r}'", "the file").replace(repr(stream), "the file")
            del exc
        gc.collect()  # the half-built MDF object goes now, while its failing __del__ is silenced
    raise InputError(path, f"unreadable MDF file (truncated or corrupt?): {problem}")


FORMAT = LogFormat("MDF4", (".mf4", ".mdf"), SIGNATURE, read_mdf)
