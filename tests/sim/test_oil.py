"""Oil temperature carried through a forecast, with a temperature-dependent CVT loss."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from benchkit.maps import MapLookup
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.oil import ThermalOil
from benchkit.sim.presets import paper_car


@pytest.fixture(scope="module")
def car(sim_maps):
    return paper_car(MapLookup(sim_maps, "piecewise").torque_loss_nm)


def test_oil_warms_from_its_start(car, implementation):
    oil = ThermalOil(initial_c=69.0)
    r = simulate(replace(car, oil=oil), get_cycle("hwfet"), "driver", implementation=implementation)
    theta = r.series["oil_temp_c"].to_numpy()
    assert theta[0] == 69.0 and theta[-1] > 75.0  # the CVT's loss heat and the warmer heat it
    assert np.all(np.diff(theta) > -0.01)  # no cooling below the thermostat on this cycle
    # the recorded temperature follows the model's own step, written here from its equation:
    # C dθ/dt = P_loss + G_w (θ_cool - θ) - G_a (θ - θ_amb), explicit, P_loss = loss x CVT input speed
    s = r.series
    k = 3000
    w_p = s["cvt_input_speed_rpm"].to_numpy() * np.pi / 30.0
    p_loss = s["cvt_loss_nm"].iloc[k] * 0.5 * (w_p[k] + w_p[k + 1])
    q = p_loss + oil.warmer_w_per_k * (oil.coolant_c - theta[k]) - oil.cooler_w_per_k * (theta[k] - oil.ambient_c)
    assert theta[k + 1] == pytest.approx(theta[k] + 0.1 * q / oil.heat_capacity_j_per_k, abs=2e-3)
    untracked = simulate(car, get_cycle("eudc"), "driver", implementation=implementation)
    assert np.isnan(untracked.series["oil_temp_c"]).all()  # not tracked


def test_temperature_dependent_loss_changes_fuel(car, implementation):
    # the kernel's oil law: loss x max(0, 1 + k (oil - 80 °C)); k < 0: less loss when hotter
    law = {"oil_loss_per_k": -0.01, "oil_loss_ref_c": 80.0}
    cold = simulate(replace(car, oil=ThermalOil(initial_c=40.0), **law), get_cycle("hwfet"),
                    implementation=implementation)
    warm = simulate(replace(car, oil=ThermalOil(initial_c=100.0), **law), get_cycle("hwfet"),
                    implementation=implementation)
    assert cold.l_per_100km > warm.l_per_100km
    assert abs(cold.audit_residual) < 0.005 and abs(warm.audit_residual) < 0.005
    # the law as written: at the first moving step the loss is the map's times the factor
    s, base = cold.series, car.cvt_loss
    k = int(np.flatnonzero(s["cvt_input_torque_nm"].abs() > 5)[0])
    want = base(s["ratio"].iloc[k], s["cvt_input_speed_rpm"].iloc[k], s["cvt_input_torque_nm"].iloc[k])
    factor = 1.0 - 0.01 * (s["oil_temp_c"].iloc[k] - 80.0)
    assert s["cvt_loss_nm"].iloc[k] == pytest.approx(want * factor, rel=1e-9)


def test_oil_loss_needs_an_oil_model(car):
    with pytest.raises(ValueError, match="oil"):
        replace(car, oil_loss_per_k=0.01)


def test_converter_slip_heat_warms_the_oil(car, implementation):
    """The converter runs in the transmission's fluid: over NEDC (converter open below 20 km/h,
    ~600 kJ of slip heat, ~900 kJ of CVT loss) the heat the oil stored plus what it exchanged
    with the warmer and the cooler equals the CVT's and the converter's loss energy of the audit.
    Before, only the CVT loss heated it and the balance missed the converter's ~40 %. Tolerance
    1 % of the heat in: the lock-up clutch's slip energy at each lock-up (in ``tc_loss_j``, not
    heating the oil; a few kJ on NEDC) and the last step's update, which the series does not hold."""
    oil = ThermalOil(initial_c=60.0)
    r = simulate(replace(car, oil=oil), get_cycle("nedc"), "driver", implementation=implementation)
    theta, dt = r.series["oil_temp_c"].to_numpy(), 0.1
    assert theta.max() < oil.thermostat_c  # one cooler conductance throughout, as below
    exchanged = dt * np.sum(oil.warmer_w_per_k * (oil.coolant_c - theta[:-1])
                            - oil.cooler_w_per_k * (theta[:-1] - oil.ambient_c))
    heat_in = oil.heat_capacity_j_per_k * (theta[-1] - theta[0]) - exchanged
    assert r.audit["tc_loss_j"] > 0.3 * r.audit["cvt_loss_j"]  # the check has something to see
    assert heat_in == pytest.approx(r.audit["cvt_loss_j"] + r.audit["tc_loss_j"], rel=0.01)


def test_the_air_stream_cools_with_the_vehicle_speed(car, implementation):
    """G_a = G_cooler + g_u u: one step of the recorded temperature, written from the equation."""
    oil = ThermalOil(initial_c=85.0, cooler_w_per_k_per_kmh=0.3)
    r = simulate(replace(car, oil=oil), get_cycle("const90"), "cruise", implementation=implementation)
    s = r.series
    theta, u = s["oil_temp_c"].to_numpy(), s["vehicle_speed_kmh"].to_numpy()
    k = int(np.flatnonzero(u > 80.0)[5])
    w_p = s["cvt_input_speed_rpm"].to_numpy() * np.pi / 30.0
    p_loss = s["cvt_loss_nm"].iloc[k] * 0.5 * (w_p[k] + w_p[k + 1])
    g_a = oil.cooler_w_per_k + 0.3 * u[k]  # the step uses the speed at its start
    q = p_loss + oil.warmer_w_per_k * (oil.coolant_c - theta[k]) - g_a * (theta[k] - oil.ambient_c)
    assert theta[k + 1] == pytest.approx(theta[k] + 0.1 * q / oil.heat_capacity_j_per_k, abs=2e-3)
    still = simulate(replace(car, oil=replace(oil, cooler_w_per_k_per_kmh=0.0)), get_cycle("const90"), "cruise",
                     implementation=implementation)
    assert still.series["oil_temp_c"].iloc[-1] > theta[-1] + 1.0  # the air stream's 27 W/K at 90 km/h


def test_no_load_oil_law_acts_on_the_maps_zero_torque_loss(car, sim_maps, implementation):
    """``no_load``: loss + k (oil - 80) L0(i, n), L0 the line through the map's two lowest grid
    torques at 0 N·m; checked against the map's table at a grid node and along a run."""
    look = car.cvt_loss.__self__
    t1, t2 = float(sim_maps.torques_nm[0]), float(sim_maps.torques_nm[1])
    i, n = float(sim_maps.ratios[3]), float(sim_maps.speeds_rpm[2])  # a grid node: the lookup is the table
    l1, l2 = look.torque_loss_nm(i, n, t1), look.torque_loss_nm(i, n, t2)
    assert float(look.no_load_loss_nm(i, n)) == pytest.approx(l1 - t1 * (l2 - l1) / (t2 - t1), rel=1e-12)
    assert l1 - t1 * (l2 - l1) / (t2 - t1) > 0.3 * l1  # drag and pump: most of the low-torque loss
    # in a run at a fixed oil temperature (a very large heat capacity holds it at 95 °C), at the
    # first moving step (converter open: the recorded input torque is the one the loss used)
    law = {"oil_loss_per_k": -0.02, "oil_loss_ref_c": 80.0, "oil_loss_law": "no_load"}
    held = ThermalOil(initial_c=95.0, heat_capacity_j_per_k=1e15)
    s = simulate(replace(car, oil=held, **law), get_cycle("hwfet"), "driver", implementation=implementation).series
    k = int(np.flatnonzero(s["cvt_input_torque_nm"].abs() > 5)[0])
    r_k, n_k, t_k = s["ratio"].iloc[k], s["cvt_input_speed_rpm"].iloc[k], s["cvt_input_torque_nm"].iloc[k]
    want = look.torque_loss_nm(r_k, n_k, t_k) - 0.02 * 15.0 * float(look.no_load_loss_nm(r_k, n_k))
    assert s["cvt_loss_nm"].iloc[k] == pytest.approx(want, rel=1e-9)
    with pytest.raises(ValueError, match="oil_loss_law"):
        replace(car, oil=held, oil_loss_per_k=0.01, oil_loss_law="viscous")
