"""Per-car calibration on one measured cycle (``benchkit fleet --calibrate-on``), on synthetic cars.

Truth here is built into the synthetic cars: each car burns its stored forecast fuel times its
own factor (a car whose engine is more or less efficient than the generic car's, nothing else),
so one fuel-map factor fitted on either cycle gives the other exactly (hand calculation below);
with measurement noise, the calibration must never see the cycle it forecasts.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from tests.fleet.test_fleet import L100, _synthetic

from benchkit.fleet.analysis import analyse, score_frozen
from benchkit.fleet.calibration import calibrate_cars
from benchkit.fleet.fitted import FleetModel, fit_model
from benchkit.fleet.models import COLD_W, HOT_W


def _own_factor_cars(n: int, seed: int, noise: float = 0.0) -> tuple[pd.DataFrame, np.ndarray]:
    """Cars whose every measured fuel is its stored forecast times the car's factor (0.6..0.9),
    times ``noise`` (relative SD) per measurement; (table, factors)."""
    t = _synthetic(n, cold_penalty=0.0, seed=seed)
    rng = np.random.default_rng(seed + 100)
    k = rng.uniform(0.6, 0.9, n)
    fuel = {b: k * t[f"{b}_fuel_l"] * rng.normal(1.0, noise, n) for b in ("bag1", "bag2", "bag3", "hwfet")}
    return measured(t, fuel), k


def measured(t: pd.DataFrame, fuel: dict) -> pd.DataFrame:
    """``t`` with the measured mpg of the cars' fuels [L] per FTP bag and HWFET: each bag's, the FTP
    composite by EPA's weighting of the cold- and hot-start UDDS, HWFET's."""
    for b in ("bag1", "bag2", "bag3"):
        t[f"ftp_{b}_mpg"] = L100 * t[f"{b}_km"] / (100 * fuel[b])
    d1, d2, d3 = (t[f"bag{b}_km"] for b in (1, 2, 3))
    fc = COLD_W * (fuel["bag1"] + fuel["bag2"]) / (d1 + d2) + HOT_W * (fuel["bag3"] + fuel["bag2"]) / (d3 + d2)
    t["ftp_mpg"] = L100 / (100 * fc)
    t["hwfet_mpg"] = L100 * t["hwfet_km"] / (100 * fuel["hwfet"])
    return t


def test_one_fuel_map_factor_on_either_cycle_gives_the_other_by_hand():
    t, k = _own_factor_cars(30, seed=3)
    model = fit_model(t.iloc[:20], ())  # fitted on other cars: one fleet factor exp(b0)
    test = t.iloc[20:].reset_index(drop=True)
    fleet = np.exp(model.hot.b0)
    for on, other in (("ftp", "hwfet"), ("hwfet", "ftp")):
        pred, factor = calibrate_cars(model, test, on, "fuel_map")
        # by hand: the car's factor is its own k over the fleet's, and the other cycle is measured
        assert np.allclose(factor * fleet, k[20:], rtol=1e-9)
        assert np.allclose(pred[other], test[f"{other}_mpg"], rtol=1e-9)
        for b in ("bag1", "bag2", "bag3"):
            assert np.allclose(pred[b], test[f"ftp_{b}_mpg"], rtol=1e-9)
    with pytest.raises(ValueError, match="calibrate on"):
        calibrate_cars(model, test, "us06", "fuel_map")


def test_a_factor_outside_its_range_is_no_calibration():
    t, _ = _own_factor_cars(20, seed=4)
    model = fit_model(t, ())
    t.loc[3, "ftp_mpg"] *= 20.0  # a measurement of another car: the factor would be 1/20 of the fleet's
    pred, factor = calibrate_cars(model, t, "ftp", "fuel_map")
    assert factor[3] < 0.2 and np.isnan(pred["hwfet"][3]) and np.isfinite(np.delete(pred["hwfet"], 3)).all()


def test_a_refused_car_is_counted_and_said_never_silently_dropped():
    """A car with no calibration (its factor outside the range) leaves the figures with its count in
    the summary and in the printed line."""
    from benchkit.fleet.calibrated import calibration_lines
    from benchkit.fleet.calibration import figures

    out = pd.DataFrame({"calibrated_ftp_hwfet_err_pct": [1.0, -2.0, np.nan, 3.0], "hwfet_mpg": [40.0] * 4})
    for b in ("bag1", "bag2", "bag3"):
        out[f"calibrated_ftp_{b}_err_pct"] = [1.0, 1.0, np.nan, 1.0]
    s = figures(out, "calibrated", "ftp")
    assert s["calibrated_ftp_hwfet_cars"] == 3 and s["calibrated_ftp_hwfet_refused_cars"] == 1
    (line,) = calibration_lines(s, "calibrated", ("ftp",))
    assert "1 car(s) not calibrated: a factor outside 0.2..5" in line, line
    # a car whose bags were not measured (the EPA file's 22 of 70) has no bag error: not a refused car
    out["ftp_bag1_mpg"] = [30.0, 30.0, 30.0, np.nan]
    out.loc[3, "calibrated_ftp_bag1_err_pct"] = np.nan
    s = figures(out, "calibrated", "ftp")
    assert s["calibrated_ftp_bag1_refused_cars"] == 1 and s["calibrated_ftp_bag1_cars"] == 2
    (line,) = calibration_lines(s, "calibrated", ("ftp",))
    assert "1 car(s) not calibrated" in line, line


@pytest.fixture(scope="module")
def nested():
    t, _ = _own_factor_cars(40, seed=5, noise=0.02)
    return t, analyse(t, k_folds=3, calibrate_on=("ftp", "hwfet"))


def test_the_nested_calibration_reaches_the_noise(nested):
    """2 % noise on each measurement, the car's factor otherwise exact: the calibrated error of
    the other cycle is the difference of two noisy measurements' errors (SD about 2.8 %), its
    median |error| about 0.67 SD = 1.9 %; the uncalibrated forecast carries the 0.6..0.9 spread."""
    t, a = nested
    s = a.summary
    for key in ("calibrated_ftp_hwfet", "calibrated_hwfet_ftp"):
        assert 0.8 < s[f"{key}_median_abs_err_pct"] < 3.0, s[f"{key}_median_abs_err_pct"]
        assert s[f"{key}_cars"] == 40
    assert s["baseline_hwfet_median_abs_err_pct"] > 3 * s["calibrated_ftp_hwfet_median_abs_err_pct"]
    # the calibrated interval is the narrower one, and it still covers (90 % intervals, 40 cars)
    for cal, unc in (("calibrated_ftp_hwfet", "baseline_hwfet"), ("calibrated_hwfet_ftp", "baseline_ftp")):
        assert s[f"{cal}_half_width90_median_pct"] < 0.5 * s[f"{unc}_half_width90_median_pct"]
        assert s[f"{cal}_coverage90_pct"] >= 80.0


def test_the_calibration_never_sees_the_cycle_it_forecasts(nested):
    """A held-out car's calibrated HWFET (from its FTP) and its interval do not move when its own
    measured HWFET does; the same for FTP from HWFET. Calibrating on the forecast cycle (leakage)
    fails this."""
    t, a = nested
    fold0 = (a.table["fold"] == a.table["fold"].iloc[0]).to_numpy()
    for on, other in (("ftp", "hwfet"), ("hwfet", "ftp")):
        moved = t.copy()
        moved.loc[fold0, f"{other}_mpg"] *= 0.95  # 5 % more fuel on the forecast cycle
        b = analyse(moved, k_folds=3, calibrate_on=(on,))
        assert len(b.table) == len(a.table)  # every car still scored
        for c in ("mpg", "lo90_mpg", "hi90_mpg"):
            col = f"calibrated_{on}_{other}_{c}"
            assert np.allclose(a.table[col][fold0], b.table[col][fold0], rtol=1e-12), col


def test_a_frozen_model_calibrates_another_table_fitting_nothing_there(nested, monkeypatch):
    """``fleet OTHER.csv --model-from analysis.json --calibrate-on ftp``: the record read back,
    each car of the other table calibrated on its own FTP, its bounds from the record alone."""
    _, a = nested
    record = json.loads(json.dumps(a.summary["model"]))
    model = FleetModel.from_dict(record)
    other, k = _own_factor_cars(25, seed=6)

    def no_fit(*args, **kwargs):
        raise AssertionError("fitted on the scored table")

    import benchkit.fleet.analysis as analysis
    import benchkit.fleet.calibrated as calibrated
    import benchkit.fleet.fitted as fitted

    for mod in (analysis, calibrated, fitted):
        for name in ("fit_model", "choose_calibration", "conformal_bounds", "fit_hot_factor"):
            if hasattr(mod, name):
                monkeypatch.setattr(mod, name, no_fit)
    table, s = score_frozen(other, model, ("ftp",))
    cal = s["calibrated"]
    assert cal["specification"] == record["calibration"]["specification"] == "fuel_map"
    # by hand: noise-free cars, so the other cycle is met exactly and the factor is k over the fleet's
    assert np.allclose(table["frozen_calibrated_ftp_hwfet_mpg"], other["hwfet_mpg"], rtol=1e-9)
    assert np.allclose(table["frozen_calibrated_ftp_factor"] * np.exp(model.hot.b0), k, rtol=1e-9)
    lo, hi = record["calibration"]["ftp"]["hwfet"]
    assert lo < 0 < hi
    assert np.allclose(table["frozen_calibrated_ftp_hwfet_lo90_mpg"], other["hwfet_mpg"] * np.exp(lo))
    assert cal["frozen_calibrated_ftp_hwfet_coverage90_pct"] == 100.0
    only_ftp = {**record, "calibration": {k2: v for k2, v in record["calibration"].items() if k2 != "hwfet"}}
    with pytest.raises(ValueError, match="not hwfet"):
        score_frozen(other, FleetModel.from_dict(only_ftp), ("hwfet",))
    bare = FleetModel.from_dict({k2: v for k2, v in record.items() if k2 != "calibration"})
    with pytest.raises(ValueError, match="no calibration"):
        score_frozen(other, bare, ("ftp",))


@pytest.mark.slow  # about 90 s: two fleet runs, on the two halves of the bundled EPA file
def test_the_command_calibrates_another_table_with_a_frozen_model(processed, tmp_path):
    """``benchkit fleet B.csv --model-from A/analysis.json --calibrate-on ftp`` on EPA cars: the
    model of table A (half A of the confirmation split, its calibration record) calibrates each car
    of table B on its own FTP; the frozen calibrated HWFET is the frozen forecast times the car's
    factor (a fuel-map factor multiplies every fuel: by hand), its bounds the record's."""
    from tests.fleet.test_fleet import _epa
    from typer.testing import CliRunner

    from benchkit.cli import app
    from benchkit.fleet.confirmation import halves

    epa = _epa()
    h = halves(epa)
    epa[h == "A"].to_csv(tmp_path / "a.csv", index=False)
    epa[h == "B"].to_csv(tmp_path / "b.csv", index=False)
    base = ["--processed", str(processed), "--out", str(tmp_path / "out"), "--folds", "4", "--json"]
    ra = CliRunner().invoke(app, ["fleet", str(tmp_path / "a.csv"), *base, "--calibrate-on", "ftp"])
    assert ra.exit_code == 0, ra.output
    record = json.loads(ra.stdout)["model"]["calibration"]
    model_from = tmp_path / "out" / "a" / "analysis.json"
    rb = CliRunner().invoke(app, ["fleet", str(tmp_path / "b.csv"), *base, "--calibrate-on", "ftp",
                                  "--model-from", str(model_from)])
    assert rb.exit_code == 0, rb.output
    out = json.loads(rb.stdout)
    cal = out["frozen"]["calibrated"]
    assert cal["specification"] == record["specification"]
    lo, hi = record["ftp"]["hwfet"]
    assert lo is not None and hi is not None and lo < 0 < hi, record["ftp"]  # enough held-out residuals for 90 %
    cars = [c for c in out["cars"] if np.isfinite(c.get("frozen_calibrated_ftp_hwfet_mpg", np.nan))]
    assert len(cars) >= 10
    for c in cars:
        if record["specification"] == "fuel_map":
            assert c["frozen_calibrated_ftp_hwfet_mpg"] == pytest.approx(c["frozen_hwfet_mpg"] / c["frozen_calibrated_ftp_factor"])
        assert c["frozen_calibrated_ftp_hwfet_lo90_mpg"] == pytest.approx(c["frozen_calibrated_ftp_hwfet_mpg"] * np.exp(lo))
        assert c["frozen_calibrated_ftp_hwfet_hi90_mpg"] == pytest.approx(c["frozen_calibrated_ftp_hwfet_mpg"] * np.exp(hi))
    assert "frozen model, each car calibrated on its own measurement" in rb.stderr
    # B's own error is the frozen calibration's: the calibrated HWFET much closer than the frozen forecast
    assert cal["frozen_calibrated_ftp_hwfet_median_abs_err_pct"] < out["frozen"]["frozen_hwfet_median_abs_err_pct"]


def test_every_choice_behind_a_calibrated_forecast_and_its_interval_is_made_without_its_cars(monkeypatch):
    """Nested all the way: each outer fold chooses its fleet model's extensions and its calibration
    specification on its own training cars, even where the whole table confirms no extension (that
    choice saw the held-out cars); and each inner fold behind the fold's 90 % interval chooses both
    again on the inner training cars (the outer fold's choice, made on all of them, would score
    every inner car with a choice it had a part in). Reusing either choice fails this (seen)."""
    from benchkit.fleet import analysis, calibrated
    from benchkit.fleet.calibration import INNER_FOLDS

    seen: dict[str, list[frozenset]] = {"extensions": [], "specification": []}
    exts, spec = analysis._chosen_on, calibrated.choose_calibration

    def spy_exts(tr, *args):
        seen["extensions"].append(frozenset(tr["test_vehicle_id"]))
        return exts(tr, *args)

    def spy_spec(tr, *args, **kw):
        seen["specification"].append(frozenset(tr["test_vehicle_id"]))
        return spec(tr, *args, **kw)

    monkeypatch.setattr(analysis, "_chosen_on", spy_exts)
    monkeypatch.setattr(calibrated, "choose_calibration", spy_spec)
    t, _ = _own_factor_cars(24, seed=7, noise=0.02)
    a = analyse(t, k_folds=3, calibrate_on=("ftp",))
    assert not a.extensions and a.summary["calibration_extensions_in_folds"]  # nothing confirmed on all cars
    everyone = frozenset(t["test_vehicle_id"])
    assert seen["specification"].count(everyone) == 1 and everyone not in seen["extensions"]  # the record's
    for kind, sets in seen.items():
        sets = [s for s in sets if s != everyone]
        for _, fold in a.table.groupby("fold"):
            train = everyone - frozenset(fold["test_vehicle_id"])
            assert sets.count(train) == 1, kind  # the outer fold's choice, on its training cars
            held = [train - s for s in sets if s < train]  # the inner folds' held-out vehicles
            assert len(held) == INNER_FOLDS and frozenset().union(*held) == train, kind
            assert sum(map(len, held)) == len(train), kind  # each inner vehicle held out once
        assert len(sets) == 3 * (1 + INNER_FOLDS), kind  # nothing else
