"""The physical warm-up (benchkit.fleet.warmup) and its cold-start extension."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_fleet import L100, _synthetic

from benchkit.fleet import warmup as wu
from benchkit.fleet.models import FleetModel, fit_model, measured_fuel_l

LHV, RHO = 43_000.0, 0.745  # J/g, kg/L: gasoline as the simulator takes it


def test_engine_temperature_and_integral_against_a_hand_calculation():
    """A constant 3.6 L/h into a 2 L engine at 25 kJ/K/L: q P = 0.3 x 1e-3 L/s x 745 g/L x
    43 kJ/g = 9610.5 W, C = 50 kJ/K, h = 40 W/K, so T = 23 + 240.26 (1 - exp(-t / 1250 s)):
    41.45 °C at 100 s, the thermostat's 90 °C at 409.2 s, and the linear shape's integral
    J = 1e-3 / 67 (67 t* - 240.26 t* + 240.26 x 1250 (1 - exp(-t* / 1250))) = 0.1934 L."""
    t = np.arange(0.0, 505.0 + 1e-9, 0.1)
    rate = np.full(t.size, 3.6)
    temp = wu.engine_temperature_c(t, rate, 2.0, 25.0, RHO, LHV)
    # the hand values above use q P / h = 240 K (9610.5 / 40 = 240.26): explicit Euler at 0.1 s
    # and that rounding stay within 0.1 K
    assert temp[1000] == pytest.approx(41.45, abs=0.1)
    assert t[np.argmax(temp >= wu.T_WARM_C)] == pytest.approx(409.2, abs=1.0)
    assert temp.max() == wu.T_WARM_C and np.all(np.diff(temp) >= 0)
    j = wu.warmup_integrals(t, rate, 2.0, RHO, LHV)
    assert j[wu.warmup_column(25.0, "linear")] == pytest.approx(0.1934, rel=0.005)  # the same rounding
    # a bigger lump warms more slowly: more of the bag is cold
    lin = [j[wu.warmup_column(c, "linear")] for c in wu.HEAT_CAPACITIES_KJ_PER_K_L]
    assert np.all(np.diff(lin) > 0)
    with pytest.raises(ValueError, match="> 0"):
        wu.engine_temperature_c(t, rate, 0.0, 25.0, RHO, LHV)


def test_the_shapes_fall_from_cold_to_warm():
    temps = np.linspace(wu.T_AMBIENT_C, wu.T_WARM_C, 50)
    for w in wu.SHAPES.values():
        v = w(temps)
        assert v[0] == pytest.approx(1.0) and v[-1] == pytest.approx(0.0) and np.all(np.diff(v) < 0)
    # the oil's viscosity falls fastest when cold: friction's share is below linear half way
    # ((nu ratio)^0.3 at 56.5 °C: 1.373 against 2.027 cold, (0.373 / 1.027) = 0.364)
    assert wu.SHAPES["viscosity"](np.array([56.5]))[0] == pytest.approx(0.364, abs=0.002)


def _with_warmup(seed: int, a: float, c: float, shape: str):
    """Synthetic cars with warm-up integrals that differ between cars and grid points, and a
    bag-1 measurement of exactly fuel x factor + a J(c, shape) (2 % noise on the others)."""
    rng = np.random.default_rng(seed)
    t = _synthetic(40, 0.0, seed)
    warm = rng.uniform(0.2, 0.9, len(t))  # how fast each car warms (its fuel power per litre)
    for j, s in enumerate(wu.SHAPES):
        for cc in wu.HEAT_CAPACITIES_KJ_PER_K_L:
            t[wu.warmup_column(cc, s)] = t["bag1_fuel_l"] * (1 - warm ** (cc / 25.0)) * (0.8 + 0.2 * j)
    meas = 0.7 * (t["bag1_fuel_l"] + a * t[wu.warmup_column(c, shape)])
    t["ftp_bag1_mpg"] = L100 * t["bag1_km"] / (100 * meas)
    return t


def test_the_warmup_fit_recovers_its_fleet_parameters():
    t = _with_warmup(3, a=0.4, c=18.0, shape="viscosity")
    m = fit_model(t, ("cold_start_warmup",))
    assert m.cold["heat_capacity_kj_per_k_l"] == 18.0 and m.cold["shape_index"] == 1.0
    # the hot factor carries the 2 % noise of the hot cycles (a fraction of a percent over 40
    # cars), which the closed-form gain absorbs in proportion: within 5 %
    assert m.cold["a"] == pytest.approx(0.4, rel=0.05)
    b1 = m.predict(t).bag1
    measured = measured_fuel_l(t["ftp_bag1_mpg"], t["bag1_km"])
    assert np.median(np.abs(measured_fuel_l(b1, t["bag1_km"]) / measured - 1)) < 0.01
    back = FleetModel.from_dict(json.loads(json.dumps(m.to_dict())))
    np.testing.assert_allclose(back.predict(t).bag1, b1, rtol=1e-12)
    with pytest.raises(ValueError, match="not on the grid"):
        FleetModel.from_dict({**m.to_dict(), "cold": {**m.cold, "heat_capacity_kj_per_k_l": 19.0}})
    with pytest.raises(ValueError, match="more than one cold-start"):
        fit_model(t, ("cold_start", "cold_start_warmup"))
