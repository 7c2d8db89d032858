"""The oil model fitted to logged oil temperatures (``benchkit.diagnose.oil_fit``).

The fitter's job is to find, on its grid, the oil model whose temperature follows a log. Its
truth here is stated in the test: logs written with a known grid point of the model (plus
0.1 K sensor noise), which the fit must return. That the fitted model then forecasts a car
that benchkit did not write is the independent drum's test (``test_diagnose.py``, the oil
cases).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from benchkit.diagnose.oil_fit import fit_thermal_oil, oil_trace_error_k2
from benchkit.io.drum import DrumLog
from benchkit.maps import MapLookup
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.oil import ThermalOil
from benchkit.sim.presets import paper_car

TRUE = {"heat_capacity_j_per_k": 9000.0, "cooler_w_per_k": 10.0, "cooler_w_per_k_per_kmh": 0.3}


@pytest.fixture(scope="module")
def car_and_logs(sim_maps):
    car = paper_car(MapLookup(sim_maps, "piecewise").torque_loss_nm)
    rng = np.random.default_rng(3)
    logs = []
    for cond, mode, start in (("hwfet", "driver", 70.0), ("const120", "cruise", 84.0), ("udc", "driver", 75.0)):
        s = simulate(replace(car, oil=ThermalOil(initial_c=start, **TRUE)), get_cycle(cond), mode).series
        ch = {"time_s": s["time_s"].to_numpy(), "oil_temp_c": s["oil_temp_c"].to_numpy() + rng.normal(0, 0.1, len(s))}
        ch["oil_temp_c"][0] = start
        logs.append(DrumLog(f"{cond}.csv", cond, mode, 1, ch, 10.0, 0.0, 1.0, 0.1, ""))
    return car, logs


def test_the_fit_returns_the_model_that_wrote_the_logs(car_and_logs):
    car, logs = car_and_logs
    oil, rms_k = fit_thermal_oil(car, logs)
    assert (oil.heat_capacity_j_per_k, oil.cooler_w_per_k, oil.cooler_w_per_k_per_kmh) == tuple(TRUE.values())
    assert rms_k < 0.15  # the sensor noise (0.1 K) and nothing else
    # and the default model is far off these logs: the fit has something to find
    assert np.sqrt(oil_trace_error_k2(car, ThermalOil(), logs)) > 1.0


def test_named_torque_causes_get_their_effects_from_one_fit_with_the_no_load_oil_law():
    """A road-load error (gear x (3 N + 0.002 u²)) and an oil effect on the no-load loss
    (-0.02 per K x L0), both named: one joint fit returns both, as written here."""
    from benchkit.diagnose.causes import no_load_torque_effects

    rng = np.random.default_rng(1)
    n = 3000
    u = rng.uniform(30, 120, n)
    gear = rng.uniform(0.1, 0.4, n)
    oil = rng.uniform(65, 105, n)
    l0 = rng.uniform(2, 6, n)
    s = pd.DataFrame({"speed_kmh": u, "gear_m": gear, "oil_temp_c": oil, "map_no_load_loss_nm": l0,
                      "map_loss_nm": l0 + rng.uniform(1, 5, n), "interp_minus_piecewise_nm": rng.normal(0, 0.3, n),
                      "torque_residual_nm": gear * (3.0 + 0.002 * u * u) - 0.02 * l0 * (oil - 80.0)
                      + rng.normal(0, 0.05, n)})
    e = no_load_torque_effects(s, ["road_load", "oil_temperature"])
    assert set(e) == {"road_load", "oil_temperature"}  # speed interpolation was not named
    # rel 1..2 %: 0.05 N·m of noise over 3000 samples moves the estimates by a few tenths of a percent
    assert e["oil_temperature"]["no_load_change_per_k"] == pytest.approx(-0.02, rel=0.01)
    assert e["road_load"]["df0_n"] == pytest.approx(3.0, rel=0.02)
    assert e["road_load"]["df2_n_per_kmh2"] == pytest.approx(0.002, rel=0.01)
