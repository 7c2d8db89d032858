"""The fleet-wide generic-engine friction factor (``generic_friction``, ``benchkit.fleet.shape``), the
per-car physical calibration (the non-linear branch of ``calibrate_cars``) and the choice of a
calibration specification (``benchkit.fleet.calibration_choice``), on small synthetic car tables.

Truth is written here, in a linear world that shares nothing with the code but the table's
contract: each car has stored fuels F [L] per FTP bag and HWFET (``_synthetic``) and a friction
sensitivity run at factor 1 + STEP (``<figure>_fuel_l_engine_friction`` = F + STEP G, G the car's
d fuel / d friction factor, a share of F that is larger in the urban bags than on the highway).
A car's measured fuel is k_fleet own_k (F + (x - 1 + c) G): x the fleet's friction factor, own_k
its own fuel-map factor, c its own friction offset. Noise-free, every figure below follows by hand.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from tests.fleet.test_calibration import measured
from tests.fleet.test_fleet import _synthetic

from benchkit.fleet.calibration import calibrate_cars
from benchkit.fleet.calibration_choice import choose_calibration
from benchkit.fleet.confirmation import halves
from benchkit.fleet.fitted import fit_model
from benchkit.fleet.shape import SHAPE_GRID, fit_shape, fuel_slopes, shaped

STEP = 0.25  # the engine-friction sensitivity run's factor - 1 (benchkit.sim.calibration, by contract)
#: the friction's share of each figure's fuel, d fuel / d factor over fuel: the urban bags burn
#: more of their fuel against friction (low load) than the highway does
FRICTION_SHARE = {"bag1": 0.30, "bag2": 0.36, "bag3": 0.30, "hwfet": 0.12}
K_FLEET = 0.7  # the fleet's fuel-map factor (2022 engines against the generic 1991 map)
#: how close fit_shape must come to the fleet-wide factor from noisy cars: one step of its grid
#: (SHAPE_GRID's 0.05; it cannot do better). Its spread comes mostly from the cars' own fuel-map
#: factors (0.85..1.15), which the fleet-wide fit sees as scatter: measured over 20 seeds each of
#: x = 0.70, 1.00 and 1.25 (60 cars, 1 % noise), the fit was off by one step in 1 to 4 of 20, never
#: by two (a standard error of about 0.02)
GRID_STEP = 0.05


def _friction_cars(n: int, seed: int, x, noise: float = 0.0, own=(1.0, 1.0), c=0.0) -> tuple[pd.DataFrame, dict]:
    """(table, truth): cars measured as k_fleet own_k (F + (x - 1 + c) G) times (1 + noise) per
    measurement; ``x`` and ``c`` scalars or one value per car, ``own``: the range own_k is drawn from."""
    t = _synthetic(n, cold_penalty=0.0, seed=seed)
    rng = np.random.default_rng(seed + 200)
    own_k = rng.uniform(*own, n)
    x, c = np.broadcast_to(np.asarray(x, float), n), np.broadcast_to(np.asarray(c, float), n)
    g, fuel = {}, {}
    for b, share in FRICTION_SHARE.items():
        f = t[f"{b}_fuel_l"].to_numpy(float)
        g[b] = share * f * rng.uniform(0.8, 1.2, n)  # each car's own share
        t[f"{b}_fuel_l_engine_friction"] = f + STEP * g[b]
        fuel[b] = K_FLEET * own_k * (f + (x - 1.0 + c) * g[b]) * rng.normal(1.0, noise, n)
    return measured(t, fuel), {"g": g, "own_k": own_k, "fuel": fuel}


def test_the_slopes_and_the_shaped_fuels_by_hand():
    t, truth = _friction_cars(12, seed=1, x=1.0)
    slopes = fuel_slopes(t, "engine_friction")
    for b in FRICTION_SHARE:  # (F + STEP G - F) / STEP
        assert np.allclose(slopes[b], truth["g"][b], rtol=1e-9)
    assert all(np.array_equal(v, t[f"{b}_fuel_l"]) for b, v in fuel_slopes(t, "fuel_map").items())  # linear: F
    s = shaped(t, {"engine_friction": 0.6})
    for b in FRICTION_SHARE:
        assert np.allclose(s[f"{b}_fuel_l"], t[f"{b}_fuel_l"] - 0.4 * truth["g"][b], rtol=1e-12)
    ratio = s["bag1_fuel_l"] / t["bag1_fuel_l"]  # the cold-start integrals follow bag 1's fuel
    assert np.allclose(s["cold_int_tau150_l"], t["cold_int_tau150_l"] * ratio, rtol=1e-12)
    assert shaped(t, {}) is t
    with pytest.raises(ValueError, match="no sensitivity runs of 'road_load'"):
        fuel_slopes(t, "road_load")


@pytest.mark.parametrize("x_true", [0.70, 1.30])
def test_the_fleet_friction_factor_is_the_one_the_cars_were_measured_with(x_true):
    """Noise-free, one fuel-map factor: the fit finds the grid point x_true exactly and the hot
    factor is K_FLEET (every hot residual log(measured / shaped forecast) is log K_FLEET)."""
    assert x_true in SHAPE_GRID
    t, _ = _friction_cars(20, seed=2, x=x_true)
    assert fit_shape(t, "engine_friction") == x_true
    m = fit_model(t, ("generic_friction",))
    assert m.shape == {"engine_friction": x_true}
    assert np.exp(m.hot.b0) == pytest.approx(K_FLEET, rel=1e-9)
    assert m.params["engine_friction_factor"] == x_true and "friction x 0.70" in fit_model(
        _friction_cars(20, seed=2, x=0.7)[0], ("generic_friction",)).describe()
    # the model's forecast of the cars' own fuel, by hand: K_FLEET (F + (x - 1) G)
    fuels = m.fuels(t)
    g = fuel_slopes(t, "engine_friction")
    for b in FRICTION_SHARE:
        assert np.allclose(fuels[b], K_FLEET * (t[f"{b}_fuel_l"] + (x_true - 1) * g[b]), rtol=1e-9)


def test_the_fleet_friction_factor_from_noisy_cars_with_their_own_fuel_factors():
    """1 % noise, each car its own fuel-map factor (0.85..1.15): within one grid step (GRID_STEP)."""
    for x_true, seed in ((0.7, 3), (1.0, 4), (1.25, 5)):
        t, _ = _friction_cars(60, seed=seed, x=x_true, noise=0.01, own=(0.85, 1.15))
        x = fit_shape(t, "engine_friction")
        assert abs(x - x_true) <= GRID_STEP + 1e-9, (x_true, x)


def test_a_cars_own_friction_calibrates_its_other_cycle_exactly():
    """The non-linear branch of calibrate_cars: a car that differs from the fleet by its own friction
    offset c alone; calibrated by its engine-friction factor on one cycle, its factor is 1 + c and
    its other cycle and bags are its measurements (the linear world is the sensitivity runs' secant)."""
    train, _ = _friction_cars(20, seed=6, x=0.7)
    c = np.linspace(-0.3, 0.3, 9)
    test, _ = _friction_cars(9, seed=7, x=0.7, c=c)
    model = fit_model(train, ("generic_friction",))
    assert model.shape == {"engine_friction": 0.7}
    for on, other in (("ftp", "hwfet"), ("hwfet", "ftp")):
        pred, factor = calibrate_cars(model, test, on, "engine_friction")
        assert np.allclose(factor, 1.0 + c, atol=1e-9)
        assert np.allclose(pred[other], test[f"{other}_mpg"], rtol=1e-9)
        for b in ("bag1", "bag2", "bag3"):
            assert np.allclose(pred[b], test[f"ftp_{b}_mpg"], rtol=1e-9)
    # fuel_map+generic_friction: the car's own fuel-map factor on the shaped fleet model
    test2, truth = _friction_cars(9, seed=8, x=0.7, own=(0.8, 1.2))
    pred, factor = calibrate_cars(model, test2, "ftp", "fuel_map")
    assert np.allclose(factor, truth["own_k"], rtol=1e-9) and np.allclose(pred["hwfet"], test2["hwfet_mpg"], rtol=1e-9)
    # without the fleet factor (the generic friction as built), the same car's HWFET is off
    plain = fit_model(train, ())
    off = calibrate_cars(plain, test2, "ftp", "fuel_map")[0]["hwfet"] / test2["hwfet_mpg"] - 1
    assert np.all(np.abs(off) > 0.02), off


def test_the_rule_chooses_the_fleet_friction_where_every_car_has_it():
    """x = 0.8 for every car, own fuel-map factors 0.85..1.15, 0.5 % noise: the fuel-map factor
    alone forecasts HWFET from FTP about 4 % off ((0.8 - 1) (0.12 - 0.33) in log); with the fleet
    factor, the noise. Chosen on half A, confirmed on half B."""
    t, _ = _friction_cars(40, seed=9, x=0.8, noise=0.005, own=(0.85, 1.15))
    c = choose_calibration(t, (), "huber")
    ab = c["a_to_b"]
    assert ab["chosen"] == "fuel_map+generic_friction" and ab["confirmed"] is True, ab
    assert c["specification"] == "fuel_map+generic_friction"
    scores = {s: v["score"][0] for s, v in ab["scores"].items()}
    assert set(scores) == {"fuel_map", "engine_friction", "fuel_map+generic_friction"}  # no road-load runs
    # the fuel-map factor's median |error| (FTP -> HWFET) about 4 %: its score, median / 1.5 %, above 2
    assert scores["fuel_map"] > 2.0 > scores["fuel_map+generic_friction"], scores


def test_the_rule_refuses_a_fleet_friction_that_half_b_does_not_have():
    """The cars of half A measured with x = 0.7, those of half B with x = 1 (the generic friction as
    built): A chooses the fleet factor, and fitted on A it makes B's calibrated forecasts worse
    than the fuel-map factor alone: not confirmed, the fuel-map factor is used."""
    t, _ = _friction_cars(40, seed=10, x=1.0)
    x = np.where(halves(t) == "A", 0.7, 1.0)
    t, _ = _friction_cars(40, seed=10, x=x, noise=0.005, own=(0.85, 1.15))
    c = choose_calibration(t, (), "huber")
    ab = c["a_to_b"]
    assert ab["chosen"] == "fuel_map+generic_friction" and ab["confirmed"] is False, ab
    assert c["specification"] == "fuel_map"
    new, old = ab["figures"]["fuel_map+generic_friction"], ab["figures"]["fuel_map"]
    assert new["ftp"]["median"] > old["ftp"]["median"]  # B's HWFET -> FTP worse with A's factor


def test_the_rule_keeps_the_fuel_map_factor_where_no_car_has_a_fleet_friction():
    """x = 1 for every car (the generic friction as built), own fuel-map factors, 0.5 % noise: the
    fuel-map factor is chosen on A (nothing to confirm)."""
    t, _ = _friction_cars(40, seed=11, x=1.0, noise=0.005, own=(0.85, 1.15))
    c = choose_calibration(t, (), "huber")
    assert c["a_to_b"]["chosen"] == "fuel_map" and "confirmed" not in c["a_to_b"], c["a_to_b"]
    assert c["specification"] == "fuel_map"
