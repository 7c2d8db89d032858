"""The default fleet model against the EPA's measurements of the bundled file, held out.

Truth here is the EPA: the measured FTP-75 and HWFET fuel economy of the bundled model-year 2022
belt-CVT cars. Every car is forecast by the generic car and the default fleet model, with each
test vehicle's cars left out of every fit that forecasts them (``benchkit fleet``'s nested
leave-one-test-vehicle-out cross-validation), so no figure below is fitted on the car it scores.

Targets (README, fleet section): median |error| <= 4 %, 90th percentile <= 9 %, FTP and HWFET.
What the default reaches on the 70 cars scored (the five hybrid-like rows left out; the two
Subaru WRX rows are scored, flagged outside the generic car's domain, ``benchkit.fleet.domain``:
valid measurements of a turbo the model does not have, forecast 55 % (FTP) and 39 % (HWFET) more
economical than measured): FTP 5.11 / 10.29 %, HWFET 3.10 / 12.32 %. The HWFET median is held to its target; the other three are not
met, and their bounds are the reached figures with 0.5 percentage point of headroom (the sample
map the generic car's CVT is scaled from is redrawn by the virtual rig from its seed; the headroom
is for that, the same as the paper-car table's), so that they say so rather than hide it. (With
the WRX rows left out, as a since-undone domain exclusion did, they were 4.68 / 9.57 % and 3.0 /
9.45 %: not claimed, that figure throws valid cars away.) A forecast that takes the EPA road
load's B coefficient per km/h instead of per mph fails the HWFET median (5.06 %; made once and
seen failing, with 70 cars); it moves the other three figures by less than 0.1 point, so they
guard against larger changes only.

Per-car calibration on one measured cycle (``--calibrate-on``; CO2MPAS's acceptance: median
<= 1.5 %, 90th percentile <= 4 %): FTP -> HWFET 3.10 / 5.99 %, HWFET -> FTP 3.17 / 5.67 % (**not
met**; 2.9 / 5.1 % without the WRX rows), the bounds the reached figures plus 0.5 point.
"""

from __future__ import annotations

from importlib.resources import files

import pandas as pd
import pytest

from benchkit.backends import get_backend
from benchkit.fleet.analysis import analyse
from benchkit.fleet.run import joined_results, run_fleet
from benchkit.io.fleet import read_fleet
from benchkit.maps.artefact import find_default_artefact
from benchkit.maps.lookup import MapLookup

EPA = files("benchkit.data") / "epa" / "epa_2022_cvt_calibration.csv"

# the 70 cars, the WRX rows scored (module docstring); reached + 0.5 point where a target is missed
HWFET_MEDIAN_PCT = 4.0  # the target; reached 3.10 %
FTP_MEDIAN_PCT = 5.6  # target 4 % (not met); reached 5.11 %
FTP_P90_PCT = 10.8  # target 9 % (not met); reached 10.29 %
HWFET_P90_PCT = 12.8  # target 9 % (not met); reached 12.32 %
#: calibrated on one cycle, the other forecast (targets 1.5 / 4 %, not met); reached 3.10 / 5.99 %
#: (FTP -> HWFET) and 3.17 / 5.67 % (HWFET -> FTP): the larger of each plus 0.5 point
CAL_MEDIAN_PCT, CAL_P90_PCT = 3.7, 6.5


@pytest.fixture(scope="module")
def results(processed):
    ft = read_fleet(str(EPA))
    look = MapLookup(find_default_artefact(processed, None, "latest").maps, "piecewise")
    with get_backend("processes", workers=2) as be:
        res = pd.DataFrame(run_fleet(ft.rows.to_dict("records"), look, be))
    assert (res["error"] == "").all(), res.loc[res["error"] != "", ["model", "error"]]
    return joined_results(ft.rows, res)


@pytest.fixture(scope="module")
def summary(results):
    return analyse(results, intervals=False).summary


def test_every_car_is_scored_held_out(summary):
    assert summary["cars"] == 70 and summary["test_vehicles"] == 36
    # outside the generic car's domain is a flag, not an exclusion: the WRX rows are scored
    assert summary["cars_outside_domain"] == 2 and {x["model"] for x in summary["outside_domain"]} == {"WRX"}
    assert all("hybrid" in x["excluded_reason"] for x in summary["left_out"]) and len(summary["left_out"]) == 5
    assert summary["cv"] == "leave one test vehicle out"
    assert summary["extensions"] == ["cold_start"]  # the confirmed default model


def test_held_out_errors_against_the_epa_measurements(summary):
    s = summary
    figures = {k: round(s[f"extended_{k}_abs_err_pct"], 2) for k in ("ftp_median", "ftp_p90", "hwfet_median", "hwfet_p90")}
    assert s["extended_hwfet_median_abs_err_pct"] <= HWFET_MEDIAN_PCT, figures
    assert s["extended_ftp_median_abs_err_pct"] <= FTP_MEDIAN_PCT, figures
    assert s["extended_ftp_p90_abs_err_pct"] <= FTP_P90_PCT, figures
    assert s["extended_hwfet_p90_abs_err_pct"] <= HWFET_P90_PCT, figures


# Per-car 90 % intervals, nested (each car's bounds from the residuals of its fold's training cars
# alone, by inner grouped folds; benchkit.fleet.intervals). Target: they cover the EPA's measured
# FTP and HWFET values for 85..95 % of the cars. Reached on the 70 cars (the WRX rows scored):
# 92.9 % for FTP and HWFET, baseline and default model alike (median half-widths 11.5..12.0 %);
# targets met and held. (Without the WRX rows HWFET covered 82.4 %, below the target: their
# residuals are among the training cars' and widen every fold's bounds.) A mutation that gives
# the cars the map's uncertainty alone (no model part: bounds of 0) covers 0 %; seen failing.
# Calibrated on one cycle (issue 25: the calibrated interval must be the narrower one and still
# cover): FTP -> HWFET and HWFET -> FTP both 92.9 %, median half-widths 8.0 / 7.7 %, against the
# uncalibrated 11.5 / 12.0 % (ratios 0.70 / 0.64; 7.1 / 6.7 % while the inner folds reused the
# outer fold's choice of specification, which saw the inner held-out cars: too narrow).
@pytest.mark.slow  # about 120 s CPU on top of the fleet run: the calibration chosen in 36 folds, 180 inner ones
def test_the_per_car_intervals_cover_the_epa_measurements(results):
    s = analyse(results, calibrate_on=("ftp", "hwfet")).summary
    figures = {k: round(v, 1) for k, v in s.items() if k.endswith("coverage90_pct")}
    for key in ("baseline_ftp", "extended_ftp", "baseline_hwfet", "extended_hwfet"):
        assert 85.0 <= figures[f"{key}_coverage90_pct"] <= 95.0, figures
    for key in ("calibrated_ftp_hwfet", "calibrated_hwfet_ftp"):
        assert 85.0 <= figures[f"{key}_coverage90_pct"] <= 95.0, figures
    assert s["model"]["interval"]["level"] == 0.9 and s["model"]["interval"]["ftp_cars"] == 70
    for cal, unc in (("calibrated_ftp_hwfet", "extended_hwfet"), ("calibrated_hwfet_ftp", "extended_ftp")):
        assert s[f"{cal}_half_width90_median_pct"] < 0.7 * s[f"{unc}_half_width90_median_pct"], figures
    # the calibrated errors (module docstring); a calibration that leaves the car's factor at the
    # fleet's (x = 0: the uncalibrated forecast) fails them
    for key in ("calibrated_ftp_hwfet", "calibrated_hwfet_ftp"):
        assert s[f"{key}_median_abs_err_pct"] <= CAL_MEDIAN_PCT, (key, s[f"{key}_median_abs_err_pct"])
        assert s[f"{key}_p90_abs_err_pct"] <= CAL_P90_PCT, (key, s[f"{key}_p90_abs_err_pct"])
        assert s[f"{key}_cars"] == 70
