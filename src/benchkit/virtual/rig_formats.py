"""File formats the virtual rig writes its run logs in, as a real rig's software would.

``csv`` and ``parquet`` carry the contract's channel names and units. ``mf4`` (ASAM MDF4, one
channel group), ``tdms`` (NI TDMS, one group ``Rig`` with waveform timing), ``csv-eu``
(semicolon-separated, decimal comma) and ``csv-excel`` (what Excel saves as "CSV" on a German
Windows: Windows-1252 text, ``;``, decimal comma, a header with the oil channel ``Öltemp``)
carry rig-style channel names and units instead (:data:`RIG_CHANNELS`): the campaign's
``campaign.json`` gets the matching ``channel_map`` (and ``csv`` dialect, without an encoding:
the reader detects it), and MDF4/TDMS files state their units themselves. Parquet files carry
data-page CRC checksums, as benchkit's own tables do.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

#: contract channel -> (rig channel name, rig unit, factor: rig value = factor x contract value)
RIG_CHANNELS = {
    "input_speed_rpm": ("n_in", "1/min", 1.0),
    "input_torque_nm": ("T_in", "kN*m", 1e-3),
    "output_speed_rpm": ("n_out", "rpm", 1.0),
    "output_torque_nm": ("T_out", "N·m", 1.0),
    "oil_temp_c": ("T_oil", "°C", 1.0),
}
RIG_TIME = ("Zeit", "s")
TDMS_GROUP = "Rig"


def _rig_values(columns: dict[str, np.ndarray]) -> list[tuple[str, str, np.ndarray]]:
    return [
        (RIG_CHANNELS[c][0], RIG_CHANNELS[c][1], v * RIG_CHANNELS[c][2] if RIG_CHANNELS[c][2] != 1.0 else v)
        for c, v in columns.items()
        if c != "time_s"
    ]


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as CSV with the contract's channel names and units."""
    pacsv.write_csv(pa.table(columns), path)


def write_parquet(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as Parquet, contract names and units, page checksums on."""
    pq.write_table(pa.table(columns), path, write_page_checksum=True)


def write_mf4(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as ASAM MDF4: one channel group, :data:`RIG_CHANNELS`."""
    from asammdf import MDF, Signal

    t = columns["time_s"]
    mdf = MDF(version="4.10")
    mdf.append(
        [Signal(v, t, name=n, unit=u) for n, u, v in _rig_values(columns)], comment="virtual rig", common_timebase=True
    )
    mdf.save(path, overwrite=True)
    mdf.close()


def write_tdms(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as NI TDMS: group :data:`TDMS_GROUP`, waveform timing."""
    from nptdms import ChannelObject, GroupObject, TdmsWriter

    t = columns["time_s"]
    props = {"wf_start_offset": float(t[0]), "wf_increment": float(t[1] - t[0])}
    with TdmsWriter(path) as w:
        w.write_segment(
            [GroupObject(TDMS_GROUP)]
            + [
                ChannelObject(TDMS_GROUP, n, v, properties={**props, "unit_string": u})
                for n, u, v in _rig_values(columns)
            ]
        )


def _semicolon_decimal_comma(columns: dict[str, np.ndarray], names: dict[str, str] | None = None) -> str:
    names = names or {}
    table = pa.table({RIG_TIME[0]: columns["time_s"], **{names.get(n, n): v for n, _, v in _rig_values(columns)}})
    sink = pa.BufferOutputStream()
    pacsv.write_csv(table, sink, pacsv.WriteOptions(delimiter=";", quoting_style="none", quoting_header="none"))
    # the header has no '.', so every '.' is a decimal point
    return sink.getvalue().to_pybytes().decode("utf-8").replace(".", ",")


def write_csv_eu(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as UTF-8 CSV with ``;``, decimal commas, rig names."""
    path.write_bytes(_semicolon_decimal_comma(columns).encode("utf-8"))


#: rig channel names of ``csv-excel`` that differ from :data:`RIG_CHANNELS` (a German header)
EXCEL_NAMES = {"T_oil": "Öltemp"}
#: the text encoding of ``csv-excel`` logs (Excel's "CSV" on a Western European Windows)
EXCEL_ENCODING = "cp1252"


def write_csv_excel(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a run log (:attr:`RigFormat.write`) as Excel's German CSV: cp1252, ``;``, :data:`EXCEL_NAMES`."""
    path.write_bytes(_semicolon_decimal_comma(columns, EXCEL_NAMES).encode(EXCEL_ENCODING))


@dataclass(frozen=True)
class RigFormat:
    """A format the virtual rig writes: extension, writer and what campaign.json says about it.

    Attributes
    ----------
    extension : str
        The log files' extension, without the dot.
    write : callable
        ``write(path, columns)``: writes the run log ``columns`` (a dict of the contract's channel
        names, ``time_s`` [s], ``input_speed_rpm`` [r/min], ``input_torque_nm`` [N·m], ..., to
        arrays of one value per sample) to the file ``path``, replacing it.
    channel_map : dict or None
        The ``channel_map`` campaign.json needs for the rig's channel names (None: the contract's).
    csv : dict or None
        The ``csv`` dialect campaign.json states (None: the contract's).
    """

    extension: str
    write: Callable[[Path, dict[str, np.ndarray]], None]
    channel_map: dict | None = None
    csv: dict | None = None


def _map(with_units: bool, group: str | None = None, names: dict[str, str] | None = None) -> dict:
    out = {}
    for c, (name, unit, _) in RIG_CHANNELS.items():
        entry = {"channel": (names or {}).get(name, name)}
        if with_units:
            entry["unit"] = unit
        if group:
            entry["group"] = group
        out[c] = entry
    return out


RIG_FORMATS: dict[str, RigFormat] = {
    "csv": RigFormat("csv", write_csv),
    "parquet": RigFormat("parquet", write_parquet),
    "mf4": RigFormat("mf4", write_mf4, channel_map=_map(False)),
    "tdms": RigFormat("tdms", write_tdms, channel_map=_map(False, TDMS_GROUP)),
    "csv-eu": RigFormat(
        "csv",
        write_csv_eu,
        channel_map={"time_s": {"channel": RIG_TIME[0], "unit": RIG_TIME[1]}, **_map(True)},
        csv={"delimiter": ";", "decimal_mark": ","},
    ),
    "csv-excel": RigFormat(
        "csv",
        write_csv_excel,
        channel_map={"time_s": {"channel": RIG_TIME[0], "unit": RIG_TIME[1]}, **_map(True, names=EXCEL_NAMES)},
        csv={"delimiter": ";", "decimal_mark": ","},
    ),
}
