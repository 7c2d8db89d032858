"""``runs.csv`` (data contract section 1): one row per logged run.

The contract's file is comma-separated UTF-8; a spreadsheet's is read as well: the text
encoding as for the run logs (``campaign.json``'s ``csv.encoding``, else detected,
:mod:`benchkit.io.formats.text`), the delimiter (``,``, ``;`` or tab) and the decimal mark
detected from the file itself (a campaign's ``csv`` delimiter is that of its run logs).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.errors import InputError
from benchkit.io.formats import text as text_encoding
from benchkit.io.formats.csv_dialect import decimal_evidence, detect_delimiter
from benchkit.io.plausible import RUN_INDEX_RANGES, check_range

KINDS = ("cvt", "input_equipment", "output_equipment")
INDEX_COLUMNS = ("file", "kind", "ratio", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "repeat")
#: set-point columns each kind needs
REQUIRED_BY_KIND = {
    "cvt": ("ratio", "input_speed_rpm", "input_torque_nm"),
    "input_equipment": ("input_speed_rpm",),
    "output_equipment": ("output_speed_rpm",),
}


@dataclass
class RunIndex:
    """Valid rows of ``runs.csv`` and the rows refused, with their reasons.

    ``rows`` has the contract's columns (floats, ``repeat`` int) plus ``row`` (1-based data row).
    ``refused`` has ``row``, ``file`` and ``reason``.
    """

    rows: pd.DataFrame
    refused: pd.DataFrame
    #: notes on how the file was read (a guessed text encoding), for the campaign's warnings
    notes: tuple[str, ...] = ()


def read_run_index(folder: str | Path, encoding: str = text_encoding.AUTO) -> RunIndex:
    """Read and validate ``<folder>/runs.csv``.

    A file-level fault (missing, unreadable, a required column absent) raises
    :class:`InputError`; a row-level fault refuses that row only, with its reason.
    ``encoding``: the campaign's declared text encoding (``auto``: detected).
    """
    path = Path(folder) / "runs.csv"
    if not path.is_file():
        raise InputError(path, "runs.csv is missing: it lists every run (columns " + ", ".join(INDEX_COLUMNS) + ")")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot read the file: {exc.strerror}") from None
    decoded = text_encoding.decode(path, data, encoding)
    text = decoded.text.lstrip("\ufeff")
    lines = text.splitlines()
    delimiter = detect_delimiter(lines[0]) if lines else ","
    mark = (decimal_evidence(lines[1:], delimiter)[0] or ".") if delimiter != "," else "."
    try:
        df = pd.read_csv(io.StringIO(text), sep=delimiter, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(path, f"not a readable CSV table: {str(exc).strip()}") from None
    df.columns = [c.strip() for c in df.columns]
    header = [c.strip() for c in next(csv.reader(lines[:1], delimiter=delimiter), [])]
    twice = sorted({c for c in header if c and header.count(c) > 1})  # (read_csv renames a repeat to "c.1")
    if twice:
        raise InputError(
            path, f"the header names the column '{twice[0]}' twice (after trimming spaces): which one holds the "
            "values cannot be told", channel=twice[0],
        )  # fmt: skip
    for col in ("file", "kind", "repeat"):
        if col not in df.columns:
            raise InputError(path, f"required column '{col}' is missing; found {list(df.columns)}", channel=col)
    for col in INDEX_COLUMNS:
        if col not in df.columns:
            df[col] = ""
    good, refused = [], []
    columns = {c: df[c].tolist() for c in df.columns}  # (not to_dict: it iterates Arrow strings cell by cell)
    for k, rec in enumerate((dict(zip(columns, values)) for values in zip(*columns.values())), start=1):
        try:
            good.append(_parse_row(rec, k, mark))
        except ValueError as exc:
            refused.append({"row": k, "file": rec.get("file", ""), "reason": f"runs.csv row {k}: {exc}"})
    rows = pd.DataFrame(good, columns=["row", *INDEX_COLUMNS])
    rows["repeat"] = rows["repeat"].astype("int64")
    notes = (f"runs.csv is not UTF-8: read as {decoded.encoding}",) if decoded.guessed else ()
    return RunIndex(rows=rows, refused=pd.DataFrame(refused, columns=["row", "file", "reason"]), notes=notes)


def _num(rec: dict, col: str, required: bool, mark: str = ".") -> float:
    s = str(rec.get(col, "")).strip()
    if mark == ",":
        s = s.replace(",", ".")
    if s == "":
        if required:
            raise ValueError(f"'{col}' is empty but a {rec['kind']} run needs it")
        return np.nan
    try:
        v = float(s)
    except ValueError:
        raise ValueError(f"'{col}' = '{s}' is not a number") from None
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"'{col}' = '{s}' must be a finite non-negative number")
    check_range(col, v, RUN_INDEX_RANGES)
    return v


def _parse_row(rec: dict, k: int, mark: str = ".") -> dict:
    file = str(rec["file"]).strip()
    kind = str(rec["kind"]).strip()
    if not file:
        raise ValueError("'file' is empty")
    if kind not in KINDS:
        raise ValueError(f"kind '{kind}' is not one of {', '.join(KINDS)}")
    rec = {**rec, "kind": kind}
    need = REQUIRED_BY_KIND[kind]
    nums = {
        col: _num(rec, col, col in need, mark)
        for col in ("ratio", "input_speed_rpm", "input_torque_nm", "output_speed_rpm")
    }
    out = {"row": k, "file": file, "kind": kind, **nums}
    if kind == "cvt" and nums["ratio"] <= 0:
        raise ValueError("'ratio' must be positive")
    rep = str(rec["repeat"]).strip().replace(",", ".") if mark == "," else str(rec["repeat"]).strip()
    try:
        r = float(rep)
    except ValueError:
        raise ValueError(f"'repeat' = '{rep}' is not a whole number") from None
    if r != int(r) or r < 1:
        raise ValueError(f"'repeat' = '{rep}' must be a whole number >= 1")
    out["repeat"] = int(r)
    return out
