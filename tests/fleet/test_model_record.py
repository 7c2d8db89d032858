"""A fitted fleet model's record read back (``benchkit fleet --model-from analysis.json``): every key
checked, a bad one named with what was expected, in one line from the command (no traceback).

Truth here is the record's format as written by ``FleetModel.to_dict`` and
``benchkit.fleet.calibration.model_record``, written out by hand below.
"""

from __future__ import annotations

import copy
import json

import pytest
from tests.fleet.test_fleet import _epa
from typer.testing import CliRunner

from benchkit.cli import app
from benchkit.fleet.fitted import FleetModel

BOUNDS = {"hwfet": [-0.05, 0.04], "bag1": [-0.06, 0.03], "bag2": [-0.03, 0.03], "bag3": [-0.04, None]}
MODEL = {"format": "benchkit-fleet-model/1", "extensions": ["cold_start"], "b0": -0.3, "slopes": {}, "x0": {},
         "cold": {"p": 0.5, "tau_s": 150.0}, "estimator": "huber",
         "interval": {"level": 0.9, "ftp": [-0.1, 0.12], "hwfet": [None, 0.1], "method": "split-conformal"}}
#: a record as ``benchkit fleet --calibrate-on ftp`` writes it (``analysis.json``'s ``model``)
RECORD = {**MODEL, "calibration": {"specification": "fuel_map", "level": 0.9,
                                   "description": "the car's fuel-map factor",
                                   "residual": "log(measured mpg / calibrated forecast mpg)",
                                   "model": {k: v for k, v in MODEL.items() if k != "interval"}, "ftp": BOUNDS}}


def _with(path: str, value=...) -> dict:
    """RECORD with the key ``path`` (dotted) set to ``value``, or removed (``...``)."""
    rec = copy.deepcopy(RECORD)
    *head, last = path.split(".")
    node = rec
    for k in head:
        node = node[k]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return rec


def test_a_whole_record_reads_back_as_written():
    m = FleetModel.from_dict(copy.deepcopy(RECORD), where="model.")
    assert m.calibration == RECORD["calibration"] and m.to_dict() == RECORD  # round trip, nulls kept
    assert m.interval["hwfet"][0] == float("-inf") and m.cold == {"p": 0.5, "tau_s": 150.0}
    # a slope needs the extension whose attribute it is (forecasting a car reads that column)
    slope = {**RECORD, "slopes": {"n_v_ratio": 0.01}, "x0": {"n_v_ratio": 26.0}}
    with pytest.raises(ValueError, match=r"key 'model.slopes' / 'model.x0': expected the same columns, each of \[\]"):
        FleetModel.from_dict(slope, where="model.")
    assert FleetModel.from_dict({**slope, "extensions": ["cold_start", "n_v_ratio"]}).hot.slopes == {"n_v_ratio": 0.01}


# (key, value or ... for removed, words the error must hold besides the key)
BAD = [
    ("calibration.model", ..., "the fleet model record, it is missing"),
    ("calibration.model", "fitted on A", "a fleet model record (an object), found 'fitted on A'"),
    ("calibration.model.b0", ..., "a finite number, it is missing"),
    ("calibration.specification", ..., "one of"),
    ("calibration.specification", "warp_map", "one of ['engine_friction', 'fuel_map'"),
    ("calibration.level", "0.9", "a number in (0, 1), found '0.9'"),
    ("calibration.ftp", [1, 2], "an object of bounds"),
    ("calibration.ftp.bag2", ..., "bounds, it is missing"),
    ("calibration.ftp.hwfet", "wide", "[lower, upper]: two numbers (null for an unbounded side)"),
    ("calibration.ftp.hwfet", [0.1, -0.1], "lower <= upper"),
    ("calibration.ftp.hwfet", [0.1], "found a list of 1"),
    ("calibration", ["fuel_map"], "the calibration record"),
    ("calibration.description", 3, "a text"),
    ("b0", "-0.3", "a finite number, found '-0.3'"),
    ("slopes", [], "an object of finite numbers"),
    ("slopes", {"n_v_ratio": 0.01}, "the same columns"),  # no extension has that attribute: KeyError when used
    ("cold.p", ..., "the cold-start penalty p is missing"),  # KeyError when a car is forecast
    ("cold.tau_s", "150", "a finite number"),
    ("interval.ftp", ..., "it is missing"),
    ("interval.ftp", "narrow", "[lower, upper]"),
    ("estimator", ["huber"], "one of ['huber', 'least_squares']"),
    ("extensions", "cold_start", "a list of extension names"),
]


@pytest.mark.parametrize("key, value, words", BAD, ids=[f"{k}={'missing' if v is ... else v}" for k, v, _ in BAD])
def test_a_malformed_record_names_the_key_and_what_was_expected(key, value, words):
    with pytest.raises(ValueError) as e:
        FleetModel.from_dict(_with(key, value), where="model.")
    named = {"cold.p": "cold"}.get(key, key)  # the cold-start check names the record it checks
    assert f"key 'model.{named}'" in str(e.value) and words in str(e.value), str(e.value)


def test_the_command_says_a_malformed_calibration_in_one_line(processed, tmp_path):
    """``benchkit fleet --model-from`` with a bad ``model.calibration``: exit status 1, one line
    naming the file, the key and what was expected, before any car is forecast; no traceback."""
    _epa().iloc[[0, 6, 18]].to_csv(tmp_path / "three.csv", index=False)
    for key, value, words in (("calibration.model", ..., "the fleet model record, it is missing"),
                              ("calibration.ftp.hwfet", "wide", "[lower, upper]")):
        bad = tmp_path / "analysis.json"
        bad.write_text(json.dumps({"table": "a.csv", "model": _with(key, value)}))
        r = CliRunner().invoke(app, ["fleet", str(tmp_path / "three.csv"), "--processed", str(processed), "--out",
                                     str(tmp_path / "out"), "--model-from", str(bad), "--calibrate-on", "ftp"])
        assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.exception, r.output)
        lines = [x for x in r.stderr.splitlines() if x.startswith("error:")]
        assert len(lines) == 1 and "Traceback" not in r.output, r.output
        assert str(bad) in lines[0] and f"key 'model.{key}'" in lines[0] and words in lines[0], lines[0]
        assert "forecasting cars" not in r.output and not (tmp_path / "out").exists()  # refused before any work
