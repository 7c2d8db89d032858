"""The plain-CSV fast path of the run-log reader against pyarrow's reading of the same bytes.

``run_from_bytes`` parses a plain numeric CSV file with numpy's C reader and everything else with
pyarrow (``read_table`` + ``validate_table``). The reference here is pyarrow's path: for every
file, hand-written variants and random corruptions of a real run alike, the fast path must give
the same channels to the bit and the same error, or step aside.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from benchkit.io.channel_map import DEFAULT_SOURCE, CsvDialect, LogSource
from benchkit.io.errors import InputError
from benchkit.io.formats.csv_dialect import plain_numeric
from benchkit.io.run_log import read_table, run_bytes, run_from_bytes, validate_table

HEADER = "time_s,input_speed_rpm,input_torque_nm\n"


def _rows(n: int = 40, rate_hz: float = 20.0) -> list[str]:
    rng = np.random.default_rng(3)
    return [f"{k / rate_hz:g},{2000 + rng.normal(0, 2):.6g},{50 + rng.normal(0, 0.3):.5g}\n" for k in range(n)]


def _outcome(path: Path, fast: bool, source: LogSource = DEFAULT_SOURCE):
    """What a reader makes of the file: the channels and flags, or the error's reason and place."""
    try:
        if fast:
            log = run_from_bytes(path, run_bytes(path)[0], source, "input_equipment", 20.0, 2.0)
        else:
            log = validate_table(path, read_table(path, source, "input_equipment", 20.0)[0], "input_equipment", 20.0, 2.0)
    except InputError as exc:
        return ("error", exc.reason, exc.row, exc.channel)
    return ("log", {k: v.tobytes() for k, v in log.channels.items()}, log.n_samples, log.duration_s, log.flags)


def _same(path: Path, data: bytes, source: LogSource = DEFAULT_SOURCE) -> None:
    path.write_bytes(data)
    assert _outcome(path, True, source) == _outcome(path, False, source), data[:300]


VARIANTS = {
    "plain": HEADER + "".join(_rows()),
    "crlf": (HEADER + "".join(_rows())).replace("\n", "\r\n"),
    "blank lines": HEADER + "\n" + "".join(_rows())[:-1] + "\n\n\n",
    "no final newline": (HEADER + "".join(_rows())).rstrip("\n"),
    "quoted header": '"time_s","input_speed_rpm","input_torque_nm"\n' + "".join(_rows()),
    "integers": HEADER + "".join(f"{k / 20:g},{2000 + k % 3},{50}\n" for k in range(40)),
    "exponents and signs": HEADER + "".join(f"{k * 5e-2:.3e},+2.0E+03,-.5e1\n" for k in range(40)),
    "negative zero integer": HEADER + "".join(f"{k / 20:g},2000,{'-0' if k == 7 else '1'}\n" for k in range(40)),
    "negative zero float": HEADER + "".join(f"{k / 20:g},2000.5,{'-0.0' if k == 7 else '1.5'}\n" for k in range(40)),
    "huge integer": HEADER + "".join(f"{k / 20:g},9007199254740993,1\n" for k in range(40)),
    "ragged row": HEADER + "".join(_rows()[:10]) + "0.5,2000\n" + "".join(_rows()[11:]),
    "extra column": HEADER + "".join(r.rstrip("\n") + ",1\n" for r in _rows()),
    "empty field": HEADER + "".join(_rows()[:10]) + "0.5,,50\n" + "".join(_rows()[11:]),
    "NaN word": HEADER + "".join(_rows()[:10]) + "0.5,NaN,50\n" + "".join(_rows()[11:]),
    "spaces": HEADER + "".join(r.replace(",", ", ") for r in _rows()),
    "a word": HEADER + "".join(_rows()[:10]) + "0.5,fast,50\n" + "".join(_rows()[11:]),
    "a date": HEADER + "".join(_rows()[:10]) + "0.5,2020-01-01,50\n" + "".join(_rows()[11:]),
    "two signs": HEADER + "".join(_rows()[:10]) + "0.5,--2000,50\n" + "".join(_rows()[11:]),
    "header only": HEADER,
    "one row": HEADER + _rows()[0],
    "missing channel": "time_s,input_speed_rpm\n" + "".join(",".join(r.split(",")[:2]) + "\n" for r in _rows()),
    "duplicate column": "time_s,input_torque_nm,input_speed_rpm,input_torque_nm\n"
    + "".join(f"{k / 20:g},1,2000,{50 + k}\n" for k in range(40)),
    "time backwards": HEADER + "".join(_rows()[:10]) + "0.2,2000,50\n" + "".join(_rows()[11:]),
    "semicolons": (HEADER + "".join(_rows())).replace(",", ";"),
    "decimal commas": (HEADER + "".join(_rows())).replace(",", ";").replace(".", ","),
    "not ascii": "time_s,input_speed_rpm,input_torque_nm,bemerkung_grad\n" + "".join(r.rstrip() + ",1\n" for r in _rows()),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_fast_path_agrees_with_pyarrow(tmp_path, name):
    _same(tmp_path / "run.csv", VARIANTS[name].encode())


def test_fast_path_agrees_under_each_dialect_setting(tmp_path):
    data = (HEADER + "".join(_rows())).encode()
    for csv in ({"delimiter": ","}, {"decimal_mark": "."}, {"encoding": "utf-8"}, {"encoding": "cp1252"}, {"delimiter": ";"}):
        _same(tmp_path / "run.csv", data, LogSource(csv=CsvDialect(**csv)))


def test_a_rigs_plain_file_takes_the_fast_path():
    """The speed of ``benchkit reduce`` rests on this: a plain file is not sent to pyarrow."""
    got = plain_numeric(VARIANTS["crlf"].encode(), DEFAULT_SOURCE.csv)
    assert got is not None and got[0] == ["time_s", "input_speed_rpm", "input_torque_nm"] and got[1].shape == (40, 3)
    for name in ("NaN word", "spaces", "negative zero integer", "semicolons", "ragged row", "header only"):
        assert plain_numeric(VARIANTS[name].encode(), DEFAULT_SOURCE.csv) is None, name


def test_random_corruptions_read_alike(tmp_path):
    """400 corruptions of a run (a byte inserted, deleted or replaced, from the characters a
    plain file holds and a few it must not): both readers make the same of each."""
    base = bytearray(VARIANTS["plain"].encode())
    alphabet = b"0123456789.,-+eE\r\n \"aN;"
    rnd = random.Random(11)
    path = tmp_path / "run.csv"
    for _ in range(400):
        data = bytearray(base)
        for _ in range(rnd.randint(1, 3)):
            k = rnd.randrange(len(HEADER), len(data))
            op = rnd.choice("idr")
            if op == "i":
                data.insert(k, rnd.choice(alphabet))
            elif op == "d":
                del data[k]
            else:
                data[k] = rnd.choice(alphabet)
        _same(path, bytes(data))
