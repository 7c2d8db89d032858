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
