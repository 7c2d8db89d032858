"""A read run log onto the contract's channels: names from the channel map, units converted.

Tables (CSV, Parquet) keep their time column; files whose channels carry their own time bases
(MDF4, TDMS) are put on one grid by :mod:`benchkit.io.resample`. The result is an Arrow table
with the contract's column names and units, validated afterwards like any CSV log; for the
reducer, a timed log's channels come as one float64 array instead (:func:`contract_matrix`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from benchkit.io.channel_map import CONTRACT_CHANNELS, LogSource
from benchkit.io.errors import InputError
from benchkit.io.formats.base import RawLog, TimedLog
from benchkit.io.resample import common_grid
from benchkit.io.units import UnitProblem, conversion, same_unit


def unit_conversion(
    path: Path, contract: str, source_name: str, file_unit: str | None, map_unit: str | None
) -> tuple[float, float]:
    """``(scale, offset)`` onto the contract unit from the file's and the channel map's unit.

    Both given: they must agree. Neither: only a channel under its contract name is taken in the
    contract unit; a renamed one without a unit is an error (no unit is guessed).
    """
    try:
        if map_unit is not None and file_unit is not None and not same_unit(file_unit, map_unit, contract):
            raise InputError(
                path,
                f"the file gives unit '{file_unit}', campaign.json's channel_map.{contract}.unit says '{map_unit}'",
                channel=source_name,
            )
        unit = map_unit if map_unit is not None else file_unit
        if unit is None:
            if source_name == contract:
                return 1.0, 0.0
            raise InputError(
                path,
                f"no unit for '{source_name}' (mapped to {contract}): the file states none; give "
                f'"unit" in campaign.json\'s channel_map.{contract}',
                channel=source_name,
            )
        return conversion(unit, contract)
    except UnitProblem as exc:
        raise InputError(path, f"{exc} (the channel is mapped to {contract})", channel=source_name) from None


def _missing(path: Path, contract: str, name: str, found: list[str]) -> InputError:
    return InputError(
        path, f"channel '{name}' (channel_map.{contract} in campaign.json) is missing; found {found}", channel=name
    )


def contract_table(
    path: Path, raw: RawLog, source: LogSource, needed, sample_rate_hz: float | None, tolerance: float
) -> pa.Table:
    """The contract channels ``needed`` of a read log as an Arrow table (see the module docstring)."""
    if isinstance(raw, pa.Table):
        return _tabular(path, raw, source, needed)
    t, values = _closed_after(raw, _timed, path, raw, source, needed, sample_rate_hz, tolerance)
    return pa.table({"time_s": t, **values})


def contract_matrix(
    path: Path, raw: TimedLog, source: LogSource, needed, sample_rate_hz: float, tolerance: float
) -> tuple[list[str], np.ndarray]:
    """The contract channels ``needed`` of a log with its own time bases (MDF4, TDMS) as one array.

    The values of :func:`contract_table`'s columns, without the Arrow table: what the run's
    checks (:func:`~benchkit.io.run_log.validate_matrix`) take.

    Parameters
    ----------
    path : Path
        The run's file, for messages.
    raw : TimedLog
        The read file (closed here once its channels are taken).
    source : LogSource
        The campaign's channel map.
    needed : sequence of str
        The contract channels of the run's kind, ``time_s`` first.
    sample_rate_hz : float
        The campaign's rate [Hz], the grid of channels with their own time bases.
    tolerance : float
        Allowed relative deviation of a channel's median interval from 1 / rate.

    Returns
    -------
    names : list of str
        ``time_s`` and the channels, in ``needed`` order.
    values : numpy.ndarray
        float64, a row per sample and a column per name.
    """
    t, values = _closed_after(raw, _timed, path, raw, source, needed, sample_rate_hz, tolerance)
    return ["time_s", *values], np.column_stack([t, *values.values()])


def _closed_after(raw, fn, *args):
    """``fn(*args)``, closing the read file ``raw`` (where it has a ``close``) whatever happens."""
    try:
        return fn(*args)
    finally:
        close = getattr(raw, "close", None)
        if close is not None:
            close()


def _tabular(path: Path, table: pa.Table, source: LogSource, needed) -> pa.Table:
    if not source.mapped:
        return table  # the contract's names: validated as they are
    columns = [str(c).strip() for c in table.column_names]
    out: dict[str, pa.ChunkedArray] = {}
    for c in needed or CONTRACT_CHANNELS:
        spec = source.spec(c)
        if spec is None:
            if c in columns:
                out[c] = table.column(columns.index(c))
            continue  # absent: the validation names it
        idx = [i for i, n in enumerate(columns) if n == spec.channel]
        if not idx:
            raise _missing(path, c, spec.channel, columns)
        if len(idx) > 1:
            raise InputError(path, f"the header has {len(idx)} columns named '{spec.channel}'", channel=spec.channel)
        col = table.column(idx[0])
        scale, offset = unit_conversion(path, c, spec.channel, None, spec.unit)
        numeric = pa.types.is_floating(col.type) or pa.types.is_integer(col.type)
        if numeric and (scale, offset) != (1.0, 0.0):
            col = pc.add(pc.multiply(pc.cast(col, pa.float64()), scale), offset)
        out[c] = col
    return pa.table(out)


def _timed(
    path: Path, log, source: LogSource, needed, sample_rate_hz, tolerance
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time stamps [s] and contract channel -> values of a log with its own time bases."""
    wanted = []
    for c in needed or CONTRACT_CHANNELS:
        if c != "time_s":
            spec = source.spec(c)
            wanted.append((c, spec, *((spec.channel, spec.group) if spec is not None else (c, None))))
    found = log.get_many([(name, group) for _, _, name, group in wanted])
    series: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
    for (c, spec, name, _), s in zip(wanted, found):
        if s is None:
            if needed is None:
                continue
            if spec is not None:
                raise _missing(path, c, name, log.names())
            from benchkit.io.run_log import missing_channel_problem

            raise InputError(path, missing_channel_problem(c, log.names()), channel=c)
        scale, offset = unit_conversion(path, c, name, s.unit, spec.unit if spec is not None else None)
        values = s.values if (scale, offset) == (1.0, 0.0) else s.values * scale + offset
        series[c] = (name, s.time_s, values)
    if not series:
        raise InputError(path, f"none of the contract channels is in the file; found {log.names()}")
    if sample_rate_hz is None:
        t = next(iter(series.values()))[1]
        values = {c: v for c, (_, _, v) in series.items()}
    else:
        t, values = common_grid(path, series, sample_rate_hz, tolerance)
    return t, values
