"""NI TDMS run logs (LabVIEW rigs), read with npTDMS.

A channel is found by name in the group ``group`` of the channel map, or in the only group that
has it. Its time stamps come from the waveform properties (``wf_start_offset``,
``wf_increment``) or, where ``time_s`` is mapped, from that channel of the same group; its unit
from the ``unit_string`` property.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from benchkit.io.errors import InputError
from benchkit.io.formats.base import LogFormat, Series, first_line, quiet_library

SIGNATURE = b"TDSm"


class TdmsLog:
    """A read TDMS file (see :class:`~benchkit.io.formats.base.TimedLog`)."""

    def __init__(self, path: Path, tdms, time_spec):
        self.path = path
        self.tdms = tdms
        self.time_spec = time_spec

    def names(self) -> list[str]:
        return sorted(f"{g.name}/{c.name}" for g in self.tdms.groups() for c in g.channels())

    def get(self, name: str, group: str | None) -> Series | None:
        groups = {g.name: g for g in self.tdms.groups()}
        if group is not None:
            if group not in groups:
                raise InputError(
                    self.path,
                    f"group '{group}' (channel_map in campaign.json) is not in the file; groups: {sorted(groups)}",
                    channel=name,
                )
            having = [groups[group]] if name in [c.name for c in groups[group].channels()] else []
        else:
            having = [g for g in groups.values() if name in [c.name for c in g.channels()]]
        if not having:
            return None
        if len(having) > 1:
            raise InputError(
                self.path,
                f"channel '{name}' is in groups {[g.name for g in having]}; name the group "
                'with "group" in campaign.json\'s channel_map',
                channel=name,
            )
        ch = having[0][name]
        values = self._numbers(ch, name)
        return Series(
            self._time(having[0], ch, name, len(values)),
            values,
            str(ch.properties.get("unit_string", "")).strip() or None,
        )

    def get_many(self, requests: list[tuple[str, str | None]]) -> list[Series | None]:
        return [self.get(n, g) for n, g in requests]

    def _numbers(self, ch, name: str) -> np.ndarray:
        try:
            with quiet_library("nptdms", "nptdms"):
                values = np.asarray(ch[:])
        except Exception as exc:  # npTDMS raises several types for damaged segments
            raise InputError(
                self.path, f"unreadable TDMS channel (truncated or corrupt?): {first_line(exc)}", channel=name
            ) from None
        if values.dtype.kind not in "fiub":
            raise InputError(self.path, f"channel holds {values.dtype} values, expected numbers", channel=name)
        return values.astype(np.float64)

    def _time(self, group, ch, name: str, n: int) -> np.ndarray:
        spec = self.time_spec
        if spec is not None:
            from benchkit.io.units import UnitProblem, conversion

            if spec.channel not in [c.name for c in group.channels()]:
                raise InputError(
                    self.path,
                    f"time channel '{spec.channel}' (channel_map.time_s in campaign.json) "
                    f"is not in group '{group.name}'",
                    channel=spec.channel,
                )
            tch = group[spec.channel]
            unit = spec.unit or str(tch.properties.get("unit_string", "")).strip() or "s"
            try:
                scale, offset = conversion(unit, "time_s")
            except UnitProblem as exc:
                raise InputError(self.path, str(exc), channel=spec.channel) from None
            t = self._numbers(tch, spec.channel) * scale + offset
        else:
            try:
                t = np.asarray(ch.time_track(), dtype=np.float64)
            except (KeyError, ValueError) as exc:
                raise InputError(
                    self.path,
                    f"no time stamps: the channel has no waveform properties "
                    f"(wf_increment) and campaign.json maps no time_s channel "
                    f"({first_line(exc)})",
                    channel=name,
                ) from None
        if len(t) != n:
            raise InputError(self.path, f"{n} samples but {len(t)} time stamps", channel=name)
        return t


def read_tdms(path: Path, data: bytes, source) -> TdmsLog:
    """A TDMS file's groups and channels, read by npTDMS (the arguments are
    :class:`~benchkit.io.formats.base.LogFormat`'s ``read``'s); :class:`InputError` naming the file."""
    from nptdms import TdmsFile

    try:
        with quiet_library("nptdms", "nptdms"):
            tdms = TdmsFile.read(io.BytesIO(data))
    except Exception as exc:  # npTDMS raises many types (struct, value, KeyError) for a bad file
        raise InputError(path, f"unreadable TDMS file (truncated or corrupt?): {first_line(exc)}") from None
    if not tdms.groups():
        raise InputError(path, "unreadable TDMS file (truncated or corrupt?): no group and no channel in it")
    return TdmsLog(path, tdms, source.spec("time_s") if source is not None else None)


FORMAT = LogFormat("TDMS", (".tdms",), SIGNATURE, read_tdms)
