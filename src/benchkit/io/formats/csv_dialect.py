"""CSV run logs in any of the usual dialects: delimiter ``,`` ``;`` or tab, decimal mark ``.`` or ``,``,
text in UTF-8 (with or without a byte-order mark) or a Windows code page (:mod:`.text`).

The dialect is taken from ``campaign.json``'s ``csv`` key where set, else detected per file:
the delimiter is the one of ``;``, tab, ``,`` that occurs most in the header line (``,`` on a
tie); the decimal mark is ``,`` when the first data rows hold numbers like ``12,5`` and no
numbers like ``12.5``, else ``.``. A set dialect the file contradicts (a ``;`` delimiter the
header lacks, a decimal mark the numbers do not use) is an error naming the file, not a guess.
"""

from __future__ import annotations

import codecs
import csv as csv_module
import io
import re
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from benchkit.io.errors import InputError
from benchkit.io.formats import text as text_encoding
from benchkit.io.formats.base import LogFormat, first_line

_READ = pacsv.ReadOptions(use_threads=False)
#: rows looked at to detect the decimal mark
SNIFF_ROWS = 20
_COMMA_NUMBER = re.compile(r"[+-]?\d*,\d+(?:[eE][+-]?\d+)?")
_POINT_NUMBER = re.compile(r"[+-]?\d*\.\d+(?:[eE][+-]?\d+)?")
_HEAD_BYTES = 16384
_WORDS = {",": "comma", ";": "semicolon", "\t": "tab"}
#: schema-metadata key under which a reader leaves notes for the run's flags (comma-separated)
NOTES_KEY = b"benchkit.notes"


def detect_delimiter(header: str) -> str:
    """The delimiter of a header line: the most frequent of ``;``, tab and ``,`` (``,`` on a tie)."""
    n = {d: header.count(d) for d in (";", "\t", ",")}
    if n[";"] > max(n[","], n["\t"]):
        return ";"
    if n["\t"] > n[","]:
        return "\t"
    return ","


def decimal_evidence(lines: list[str], delimiter: str) -> tuple[str | None, int, str]:
    """The decimal mark the data rows use: ``(mark, data row, example)``; mark None when the rows
    show none (integers only) or both."""
    comma = point = None
    for k, line in enumerate(lines[:SNIFF_ROWS], start=1):
        for tok in line.split(delimiter):
            tok = tok.strip().strip('"')
            if comma is None and delimiter != "," and _COMMA_NUMBER.fullmatch(tok):
                comma = (k, tok)
            elif point is None and _POINT_NUMBER.fullmatch(tok):
                point = (k, tok)
    if comma and not point:
        return ",", *comma
    if point and not comma:
        return ".", *point
    return None, 0, ""


def dialect_of(path: Path, text: str, csv) -> tuple[str, str]:
    """``(delimiter, decimal mark)`` of a CSV file's text, from ``csv`` (a CsvDialect) or detected."""
    if csv.delimiter == "auto" and csv.decimal_mark == "auto":
        end = text.find("\n", 0, _HEAD_BYTES)
        if detect_delimiter(text[: end if end >= 0 else _HEAD_BYTES]) == ",":
            return ",", "."  # a comma-separated file cannot have decimal commas: nothing more to look at
    head = text[:_HEAD_BYTES].lstrip("\ufeff")
    lines = head.splitlines()
    if len(text) > _HEAD_BYTES and len(lines) > 1:
        lines = lines[:-1]  # the last line of a cut head may be partial
    header = lines[0] if lines else ""
    detected = detect_delimiter(header)
    delimiter = detected if csv.delimiter == "auto" else csv.delimiter
    if delimiter not in header and detected != delimiter:
        raise InputError(
            path,
            f"delimiter: campaign.json's csv.delimiter is '{_WORDS[delimiter]}' but the header "
            f"line has none; it looks {_WORDS[detected]}-separated",
        )
    mark, row, example = decimal_evidence(lines[1:], delimiter)
    if csv.decimal_mark == "auto":
        return delimiter, mark or "."
    if mark is not None and mark != csv.decimal_mark:
        raise InputError(
            path,
            f"decimal mark: campaign.json's csv.decimal_mark is '{csv.decimal_mark}' but the "
            f"numbers are written with '{mark}' (e.g. '{example}')",
            row=row,
        )
    return delimiter, csv.decimal_mark


def read_csv(path: Path, data: bytes, source) -> pa.Table:
    """A CSV run log's table in its dialect and encoding (module docstring); the arguments are
    :class:`~benchkit.io.formats.base.LogFormat`'s ``read``'s. :class:`InputError` naming the file."""
    from benchkit.io.channel_map import DEFAULT_SOURCE

    csv = (source or DEFAULT_SOURCE).csv
    decoded = text_encoding.decode(path, data, csv.encoding)
    delimiter, mark = dialect_of(path, decoded.text, csv)
    if decoded.encoding != "utf-8":  # pyarrow reads UTF-8: hand it the text as such
        data = decoded.text.lstrip("\ufeff").encode("utf-8")
    buf = pa.BufferReader(data)
    try:
        table = _parse(buf, delimiter, mark)
    except (pa.ArrowException, OSError, UnicodeDecodeError) as exc:
        raise InputError(
            path,
            f"unreadable CSV file ({_WORDS[delimiter]}-separated, decimal mark '{mark}'; "
            f"truncated or corrupt?): {first_line(exc)}",
        ) from None
    if decoded.guessed:  # the guess is stated: the run carries the note (benchkit.io.run_log.table_notes)
        table = table.replace_schema_metadata({NOTES_KEY: text_encoding.GUESSED_NOTE.encode()})
    return table


def _parse(buf, delimiter: str, mark: str) -> pa.Table:
    if delimiter == "," and mark == ".":
        return pacsv.read_csv(buf, read_options=_READ, parse_options=pacsv.ParseOptions(newlines_in_values=False))
    return pacsv.read_csv(
        buf,
        read_options=_READ,
        parse_options=pacsv.ParseOptions(delimiter=delimiter, newlines_in_values=False),
        convert_options=pacsv.ConvertOptions(decimal_point=mark),
    )


#: the bytes a plain numeric CSV body may hold: digits, signs, decimal points, exponents, commas
#: and line ends (no quotes, no spaces, no empty-field words such as ``NaN``)
_PLAIN_BODY = b"0123456789.,-+eE\r\n"
#: encodings under which an ASCII file reads as its bytes
_ASCII_READS_AS_BYTES = ("auto", "utf-8", "ascii")


def plain_numeric(data: bytes, csv) -> tuple[list[str], np.ndarray] | None:
    """The column names and values of a plain numeric CSV file, or None where it is not one.

    Plain: ASCII, comma-separated by the rule of :func:`detect_delimiter` and as ``csv`` (a
    CsvDialect) allows, every value a decimal number with ``.`` (what a rig writes). Such a file
    is parsed by numpy's C reader, 2-3 x faster than pyarrow's on a run of a few thousand values,
    and gives exactly the values :func:`read_csv` does; every other file (quotes, empty fields,
    words, another dialect, a ragged row, a negative zero that pyarrow would read as an integer
    0) returns None and is read by :func:`read_csv`, which names what is wrong with it.

    Parameters
    ----------
    data : bytes
        The file's bytes.
    csv : CsvDialect
        The campaign's CSV dialect (``campaign.json`` ``csv``).

    Returns
    -------
    plain : tuple or None
        ``(names, values)``: the header's column names (list of str) and a float64 array, a
        column per name; None where the file is not plain.
    """
    if csv.delimiter not in ("auto", ",") or csv.decimal_mark == "," or not data.isascii():
        return None
    if csv.encoding != "auto" and codecs.lookup(csv.encoding).name not in _ASCII_READS_AS_BYTES:
        return None
    nl = data.find(b"\n")
    if nl < 0:
        return None
    body = data[nl + 1 :]
    header = data[:nl].decode("ascii").rstrip("\r")
    if detect_delimiter(header) != "," or not body.strip() or body.translate(None, _PLAIN_BODY):
        return None
    names = next(csv_module.reader([header]))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            x = np.loadtxt(io.BytesIO(body), delimiter=",", comments=None, ndmin=2, dtype=np.float64)
    except (ValueError, Warning):
        return None
    if x.shape[1] != len(names) or ((x == 0) & np.signbit(x)).any():
        return None
    return names, x


FORMAT = LogFormat("CSV", (".csv", ".txt"), None, read_csv)
