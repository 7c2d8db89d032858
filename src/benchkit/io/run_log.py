"""One bench run log (data contract section 1): CSV, Parquet, MDF4 or TDMS -> validated channels.

The file's format is chosen by :mod:`benchkit.io.formats`; the campaign's channel map and units
(:mod:`benchkit.io.channel_map`) put its channels under the contract's names and units
(:mod:`benchkit.io.log_mapping`).

Checks here are about the file, not the physics: schema, unit suffixes, numbers, monotonic
time, sample rate, duration and NaN gaps. Steadiness and oil temperature are judged in
``benchkit.reduce`` where the campaign's tolerances are known.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from benchkit.io.channel_map import DEFAULT_SOURCE, LogSource
from benchkit.io.errors import InputError
from benchkit.io.formats import choose_format, csv_dialect
from benchkit.io.formats.csv_dialect import NOTES_KEY
from benchkit.io.log_mapping import contract_matrix, contract_table
from benchkit.io.robust import median_finite

#: channels each kind of run must have (contract section 1)
CHANNELS_BY_KIND = {
    "cvt": ("time_s", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "output_torque_nm", "oil_temp_c"),
    "input_equipment": ("time_s", "input_speed_rpm", "input_torque_nm"),
    "output_equipment": ("time_s", "output_speed_rpm", "output_torque_nm"),
}
#: longest NaN gap that is bridged (samples dropped and flagged) instead of excluding the run
MAX_NAN_GAP_SAMPLES = 3
#: largest share of samples that may be NaN before the run is excluded
MAX_NAN_FRACTION = 0.05
#: allowed relative deviation of the median sample interval from 1 / sample_rate
SAMPLE_RATE_TOLERANCE = 0.02
#: a run shorter than this share of the nominal duration is truncated
MIN_DURATION_FRACTION = 0.95


@dataclass
class RunLog:
    """Validated channels of one run, as float64 arrays with NaN samples removed.

    Attributes
    ----------
    path : Path
        The run's file.
    channels : dict of str to numpy.ndarray
        Each channel of the run's kind, a column of ``matrix``.
    n_samples : int
        Samples in the file, NaN samples included.
    duration_s : float
        The logged duration [s].
    matrix : numpy.ndarray
        The channels as the columns of one array, in :data:`CHANNELS_BY_KIND` order.
    flags : list of str
        The run's flags from reading (``nan_gap:N``, a guessed encoding).
    """

    path: Path
    channels: dict[str, np.ndarray]
    n_samples: int
    duration_s: float
    matrix: np.ndarray
    flags: list[str] = field(default_factory=list)


def read_table(
    path: Path, source: LogSource | None = None, kind: str | None = None, sample_rate_hz: float | None = None
) -> tuple[pa.Table, str]:
    """Read a run log once: its Arrow table and the SHA-256 of its bytes.

    Parameters
    ----------
    path : Path
        The file (.csv/.txt, .parquet, .mf4/.mdf, .tdms; chosen by content, then extension)
    source : LogSource, optional
        The campaign's channel map and CSV dialect (default: contract names, dialect detected)
    kind : str, optional
        The run's kind; its channels are the ones taken from MDF4/TDMS files and mapped tables
    sample_rate_hz : float, optional
        The campaign's rate [Hz], the grid of channels with their own time bases

    Raises
    ------
    InputError
        A missing, unreadable, truncated or corrupt file, a missing mapped channel and a unit
        that is unknown or does not fit.
    """
    data, digest = run_bytes(path)
    return _table(path, data, source or DEFAULT_SOURCE, kind, sample_rate_hz), digest


def run_bytes(path: Path) -> tuple[bytes, str]:
    """The bytes of a run log and their SHA-256 (hex); :class:`InputError` where it cannot be read."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, "file not found (it is listed in runs.csv)") from None
    except OSError as exc:
        raise InputError(path, f"cannot read the file: {exc.strerror}") from None
    return data, hashlib.sha256(data).hexdigest()


def _table(path: Path, data: bytes, source: LogSource, kind: str | None, sample_rate_hz: float | None) -> pa.Table:
    """The Arrow table of a run log's bytes, its channels under the contract's names and units."""
    fmt = choose_format(path, data)
    return _mapped_table(path, fmt.name, fmt.read(path, data, source), source, kind, sample_rate_hz)


def _mapped_table(
    path: Path, fmt_name: str, raw, source: LogSource, kind: str | None, sample_rate_hz: float | None
) -> pa.Table:
    """:func:`_table` of a format reader's result ``raw`` (a file of format ``fmt_name``)."""
    if isinstance(raw, pa.Table) and not source.mapped:
        return raw
    if kind is None and not isinstance(raw, pa.Table):
        raise InputError(
            path, f"{fmt_name} logs are read for bench runs (benchkit reduce) only; give this log as CSV or Parquet"
        )
    needed = CHANNELS_BY_KIND[kind] if kind is not None else None
    notes = table_notes(raw) if isinstance(raw, pa.Table) else []
    table = contract_table(path, raw, source, needed, sample_rate_hz, SAMPLE_RATE_TOLERANCE)
    if notes:
        table = table.replace_schema_metadata({NOTES_KEY: ",".join(notes).encode()})
    return table


def table_notes(table: pa.Table) -> list[str]:
    """Notes a reader left on the table for the run's flags (e.g. ``encoding:cp1252``, a guessed
    text encoding)."""
    meta = table.schema.metadata or {}
    raw = meta.get(NOTES_KEY, b"").decode()
    return [n for n in raw.split(",") if n]


_UNIT_WORDS = {"s": "s", "rpm": "r/min", "nm": "N·m", "c": "°C", "kmh": "km/h", "pct": "%", "lph": "L/h"}


def missing_channel_problem(name: str, columns: list[str]) -> str:
    """Why a required channel is missing, naming the columns that look like it (a wrong unit
    suffix, a bare name) or, where none does, every column the file has.

    Parameters
    ----------
    name : str
        The contract's channel name (``input_torque_nm``).
    columns : list of str
        The file's column names.
    """
    stem, unit = name.rsplit("_", 1)
    near = [c for c in columns if c.startswith(stem + "_") or c == stem]
    if near:
        return (
            f"channel '{name}' is missing; found {near}: wrong unit or name, the contract "
            f"expects '{name}' in {_UNIT_WORDS.get(unit, unit)}"
        )
    return f"required channel '{name}' is missing; found {columns}"


def require_columns(path: Path, table: pa.Table | list[str], required) -> list[str]:
    """The table's (or the names') stripped column names; :class:`InputError` naming the first
    required one missing."""
    columns = [str(c).strip() for c in (table if isinstance(table, list) else table.column_names)]
    for name in required:
        if name not in columns:
            raise InputError(path, missing_channel_problem(name, columns), channel=name)
    return columns


def numeric_channels(
    path: Path, table: pa.Table, columns: list[str], names, *, allow_boolean: bool = False
) -> dict[str, np.ndarray]:
    """The named columns as float64 arrays (an all-empty column: NaN); :class:`InputError` naming
    the first non-numeric value's row and channel."""
    idx = {c: i for i, c in enumerate(columns)}
    data: dict[str, np.ndarray] = {}
    for name in names:
        col = table.column(idx[name])
        numeric = (
            pa.types.is_floating(col.type)
            or pa.types.is_integer(col.type)
            or (allow_boolean and pa.types.is_boolean(col.type))
        )
        if pa.types.is_null(col.type):
            data[name] = np.full(table.num_rows, np.nan)
        elif numeric:
            data[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
        else:
            row, bad = first_non_numeric(col)
            raise InputError(path, f"non-numeric value '{bad}' (expected a number)", row=row, channel=name)
    return data


def numeric_matrix(path: Path, table: pa.Table, columns: list[str], names) -> np.ndarray:
    """:func:`numeric_channels` of ``names`` as one float64 array, a column each in their order."""
    data = numeric_channels(path, table, columns, names)
    return np.column_stack([data[name] for name in names])


def validate_table(path: Path, table: pa.Table, kind: str, sample_rate_hz: float, duration_s: float) -> RunLog:
    """Check one run's table against the contract and return its channels.

    Parameters
    ----------
    path : Path
        The run's file, for messages.
    table : pyarrow.Table
        The run as :func:`read_table` returns it.
    kind : str
        ``cvt``, ``input_equipment`` or ``output_equipment`` (:data:`CHANNELS_BY_KIND`).
    sample_rate_hz : float
        The campaign's logging rate [Hz].
    duration_s : float
        The campaign's nominal run length [s].

    Raises
    ------
    InputError
        A missing or non-numeric channel, too many NaN samples, time not increasing, a sample
        rate other than the campaign's, a truncated run.
    """
    needed = CHANNELS_BY_KIND[kind]
    columns = require_columns(path, table, needed)
    _enough_samples(path, table.num_rows, sample_rate_hz, duration_s)
    x = numeric_matrix(path, table, columns, needed)
    return _checked(path, x, table_notes(table), kind, sample_rate_hz, duration_s)


def validate_matrix(
    path: Path, names: list[str], values: np.ndarray, kind: str, sample_rate_hz: float, duration_s: float
) -> RunLog:
    """:func:`validate_table` of a run given as its column ``names`` and a float64 array of
    ``values``, a column per name (:func:`~benchkit.io.formats.csv_dialect.plain_numeric`,
    :func:`~benchkit.io.log_mapping.contract_matrix`)."""
    needed = CHANNELS_BY_KIND[kind]
    columns = require_columns(path, names, needed)
    _enough_samples(path, len(values), sample_rate_hz, duration_s)
    idx = {c: i for i, c in enumerate(columns)}  # a repeated name: its last column, as in numeric_matrix
    take = [idx[c] for c in needed]
    if take != list(range(values.shape[1])):  # already the kind's channels in order: no copy
        values = values[:, take]
    return _checked(path, values, [], kind, sample_rate_hz, duration_s)


def _enough_samples(path: Path, n: int, sample_rate_hz: float, duration_s: float) -> None:
    if n < 2:
        raise InputError(path, f"only {n} samples; expected about {duration_s * sample_rate_hz:.0f}")


def _checked(
    path: Path, x: np.ndarray, flags: list[str], kind: str, sample_rate_hz: float, duration_s: float
) -> RunLog:
    """The contract's checks of a run's channels ``x`` (a column per channel of ``kind``):
    NaN gaps, monotonic time, sample rate, duration."""
    needed = CHANNELS_BY_KIND[kind]
    n = len(x)
    finite = np.isfinite(x)
    if not finite.all():
        x = _bridge_nan_gaps(path, x, finite, needed)
        flags.append(f"nan_gap:{n - len(x)}")
    t = x[:, 0]
    dt = t[1:] - t[:-1]  # numpy.diff's values, without its dispatch
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 2
        raise InputError(
            path, f"time_s is not strictly increasing ({t[k - 2]:g} then {t[k - 1]:g} s)", row=k, channel="time_s"
        )
    med = float(median_finite(dt))
    nominal = 1.0 / sample_rate_hz
    if abs(med - nominal) > SAMPLE_RATE_TOLERANCE * nominal:
        raise InputError(
            path,
            f"sample interval {med:.4g} s ({1 / med:.4g} Hz); campaign.json says {sample_rate_hz:g} Hz",
            channel="time_s",
        )
    duration = float(t[-1] - t[0] + med)
    if duration < MIN_DURATION_FRACTION * duration_s:
        raise InputError(
            path,
            f"truncated: {duration:.2f} s logged ({n} samples), expected {duration_s:g} s at {sample_rate_hz:g} Hz",
        )
    channels = {name: x[:, j] for j, name in enumerate(needed)}
    return RunLog(path=path, channels=channels, n_samples=n, duration_s=duration, flags=flags, matrix=x)


def _bridge_nan_gaps(path: Path, x: np.ndarray, finite: np.ndarray, names) -> np.ndarray:
    """``x`` without its NaN samples (rows) where the gaps are short and few, else :class:`InputError`."""
    nan: np.ndarray = ~np.all(finite, axis=1)
    share = nan.mean()
    gap = longest_run(nan)
    first = int(np.argmax(nan)) + 1
    if share > MAX_NAN_FRACTION or gap > MAX_NAN_GAP_SAMPLES or nan[0]:
        bad = [name for j, name in enumerate(names) if not finite[:, j].all()]
        raise InputError(
            path,
            f"{int(nan.sum())} NaN samples ({share:.1%}), longest gap {gap} samples, first at "
            f"data row {first}, in {bad}: more than the {MAX_NAN_GAP_SAMPLES}-sample gaps "
            f"and {MAX_NAN_FRACTION:.0%} that are bridged",
        )
    return x[~nan]


def run_from_bytes(
    path: Path, data: bytes, source: LogSource | None, kind: str, sample_rate_hz: float, duration_s: float
) -> RunLog:
    """Read and validate one run log from its bytes (:func:`run_bytes`).

    A plain numeric CSV file (:func:`~benchkit.io.formats.csv_dialect.plain_numeric`) of a
    campaign without a channel map is parsed straight into an array, and the channels of a file
    with its own time bases (MDF4, TDMS) are put into one
    (:func:`~benchkit.io.log_mapping.contract_matrix`): both are checked by
    :func:`validate_matrix`. Every other file goes through the format's reader
    (:func:`read_table`) and :func:`validate_table`. All give the same channels and the same
    errors.

    Parameters
    ----------
    path : Path
        The run's file, for messages and its format's extension.
    data : bytes
        The file's bytes.
    source : LogSource or None
        The campaign's channel map and CSV dialect (None: contract names, dialect detected).
    kind : str
        ``cvt``, ``input_equipment`` or ``output_equipment``.
    sample_rate_hz : float
        The campaign's logging rate [Hz].
    duration_s : float
        The campaign's nominal run length [s].
    """
    source = source or DEFAULT_SOURCE
    fmt = choose_format(path, data)
    if not source.mapped and fmt is csv_dialect.FORMAT:
        plain = csv_dialect.plain_numeric(data, source.csv)
        if plain is not None:
            return validate_matrix(path, *plain, kind, sample_rate_hz, duration_s)
    raw = fmt.read(path, data, source)
    if not isinstance(raw, pa.Table):  # MDF4, TDMS: their channels as one array, no Arrow table
        names, values = contract_matrix(
            path, raw, source, CHANNELS_BY_KIND[kind], sample_rate_hz, SAMPLE_RATE_TOLERANCE
        )
        return validate_matrix(path, names, values, kind, sample_rate_hz, duration_s)
    table = _mapped_table(path, fmt.name, raw, source, kind, sample_rate_hz)
    return validate_table(path, table, kind, sample_rate_hz, duration_s)


def read_run_log(
    path: str | Path, kind: str, sample_rate_hz: float, duration_s: float = 10.0, source: LogSource | None = None
) -> RunLog:
    """Read and validate one run log.

    Parameters
    ----------
    path : str or Path
        The run's file (.csv, .parquet, .mf4, .tdms)
    kind : str
        ``cvt``, ``input_equipment`` or ``output_equipment``
    sample_rate_hz : float
        Nominal logging rate [Hz]
    duration_s : float, optional
        Nominal run length [s]
    source : LogSource, optional
        The campaign's channel map and CSV dialect (default: contract names)
    """
    path = Path(path)
    return run_from_bytes(path, run_bytes(path)[0], source, kind, sample_rate_hz, duration_s)


def longest_run(mask: np.ndarray) -> int:
    """The length of the longest run of True in a boolean array [samples] (0 where none)."""
    if not mask.any():
        return 0
    d = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int((ends - starts).max())


def first_non_numeric(col: pa.ChunkedArray) -> tuple[int, str]:
    """The 1-based data row and text of a column's first value that is not a number."""
    values = col.to_pylist()
    for k, v in enumerate(values, start=1):
        if v is None:
            continue
        try:
            float(v)
        except (TypeError, ValueError):
            return k, str(v)
    return 1, str(values[0])
