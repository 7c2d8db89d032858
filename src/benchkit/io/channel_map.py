"""``campaign.json``'s channel map and CSV dialect: how a rig's own files map onto the contract.

Two optional keys (benchkit extensions; the contract allows extra keys)::

    "channel_map": {"input_torque_nm": {"channel": "T_in", "unit": "kN*m"},
                    "oil_temp_c": {"channel": "Oil", "group": "Rig"}, ...},
    "csv": {"delimiter": ";", "decimal_mark": ",", "encoding": "cp1252"}

A contract channel without an entry is read under its contract name, in the contract unit.
``unit`` may be left out where the file states the channel's unit (MDF4, TDMS); where both
state one they must agree. ``group`` names a TDMS group or an MDF4 channel group's acquisition
name. Both keys are validated when the campaign is read: an unknown contract channel, an unknown
or unfitting unit, or one source channel mapped to two contract channels is a clear error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, field_validator

from benchkit.io.errors import InputError, validated
from benchkit.io.units import UnitProblem, conversion

#: every channel a run log can carry (data contract section 1)
CONTRACT_CHANNELS = (
    "time_s",
    "input_speed_rpm",
    "input_torque_nm",
    "output_speed_rpm",
    "output_torque_nm",
    "oil_temp_c",
)


class ChannelSpec(BaseModel):
    """Where one contract channel is in the rig's files."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    channel: str = Field(min_length=1)
    unit: Optional[str] = None
    group: Optional[str] = None

    @field_validator("channel", "unit", "group")
    @classmethod
    def _strip(cls, v):
        if v is not None and not v.strip():
            raise ValueError("must not be empty")
        return v.strip() if v is not None else v


class CsvDialect(BaseModel):
    """Delimiter, decimal mark and text encoding of the campaign's CSV files (run logs and
    ``runs.csv``); ``auto``: detected per file (:mod:`benchkit.io.formats.text`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    delimiter: Literal[",", ";", "\t", "auto"] = "auto"
    decimal_mark: Literal[".", ",", "auto"] = "auto"
    encoding: str = "auto"

    @field_validator("encoding")
    @classmethod
    def _codec(cls, v: str) -> str:
        from benchkit.io.formats.text import check_codec

        return check_codec(v.strip())


@dataclass(frozen=True)
class LogSource:
    """How to read a campaign's run logs (picklable: it travels to the reader processes).

    ``channels`` holds ``(contract channel, ChannelSpec)`` pairs for the mapped channels only.
    """

    channels: tuple[tuple[str, ChannelSpec], ...] = ()
    csv: CsvDialect = CsvDialect()

    def spec(self, contract_channel: str) -> ChannelSpec | None:
        for name, spec in self.channels:
            if name == contract_channel:
                return spec
        return None

    @property
    def mapped(self) -> bool:
        return bool(self.channels)


DEFAULT_SOURCE = LogSource()


def log_source(extra: dict | None, path: str | Path) -> LogSource:
    """The :class:`LogSource` of a campaign from ``campaign.json``'s extra keys.

    Parameters
    ----------
    extra : dict
        The keys of ``campaign.json`` beyond the contract's (``CampaignMeta.model_extra``)
    path : str or Path
        The ``campaign.json`` file, for messages

    Raises
    ------
    InputError
        Naming ``campaign.json`` and the key or channel at fault
    """
    extra = extra or {}
    raw_map = extra.get("channel_map", {})
    if not isinstance(raw_map, dict):
        raise InputError(
            path, 'key \'channel_map\': expected an object of contract channel -> {"channel": ..., "unit": ...}'
        )
    twice = _keys_given_twice(path) if raw_map else []
    if twice:
        raise InputError(
            path,
            f"key 'channel_map': {twice[0]} is given twice (JSON keeps only the last); map each contract channel once",
            channel=twice[0],
        )
    pairs: list[tuple[str, ChannelSpec]] = []
    seen: dict[tuple[str | None, str], str] = {}
    for name, entry in raw_map.items():
        if name not in CONTRACT_CHANNELS:
            raise InputError(
                path, f"key 'channel_map.{name}': not a contract channel; channels: " + ", ".join(CONTRACT_CHANNELS)
            )
        if isinstance(entry, str):
            entry = {"channel": entry}
        spec = validated(ChannelSpec, entry, path, key_prefix=f"channel_map.{name}.")
        key = (spec.group, spec.channel)
        if key in seen:
            raise InputError(
                path,
                f"key 'channel_map': source channel '{spec.channel}' is mapped to both "
                f"{seen[key]} and {name}; each source channel feeds one contract channel",
                channel=spec.channel,
            )
        seen[key] = name
        if spec.unit is not None:
            try:
                conversion(spec.unit, name)
            except UnitProblem as exc:
                raise InputError(path, f"key 'channel_map.{name}.unit': {exc}", channel=spec.channel) from None
        pairs.append((name, spec))
    dialect = validated(CsvDialect, extra.get("csv", {}), path, key_prefix="csv.")
    if dialect.delimiter == "," and dialect.decimal_mark == ",":
        raise InputError(
            path,
            "key 'csv': the delimiter and the decimal mark are both ','; "
            "a comma-decimal CSV needs another delimiter (';' or a tab)",
        )
    return LogSource(channels=tuple(pairs), csv=dialect)


def _keys_given_twice(path: str | Path) -> list[str]:
    """Contract channels that occur twice as keys of one JSON object in ``path`` (``json`` itself
    keeps the last silently)."""
    import json

    twice: list[str] = []

    def hook(pairs):
        keys = [k for k, _ in pairs]
        twice.extend(sorted({k for k in keys if keys.count(k) > 1 and k in CONTRACT_CHANNELS}))
        return dict(pairs)

    try:
        json.loads(Path(path).read_text(encoding="utf-8"), object_pairs_hook=hook)
    except (OSError, ValueError):
        return []
    return twice
