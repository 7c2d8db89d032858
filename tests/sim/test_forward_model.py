"""The forward simulator: energy balance, trace following, TC lock-up, variogram optimality."""

from __future__ import annotations

import numpy as np
import pytest

from benchkit.maps import MapLookup
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.presets import paper_car
from benchkit.sim.variogram import evaluate_ratios


@pytest.fixture(scope="module")
def maps(sim_maps):
    return sim_maps


@pytest.fixture(scope="module")
def car(maps):
    return paper_car(MapLookup(maps, "piecewise").torque_loss_nm)


@pytest.fixture(scope="module")
def nedc(car, implementation):
    """NEDC with the human driver, once with the compiled kernel and once as plain Python."""
    return simulate(car, get_cycle("nedc"), "driver", implementation=implementation)


def test_energy_audit_closes(nedc):
    # engine work = accessory + TC + CVT + brake + road load + kinetic-energy change, within 0.5 %
    # of the positive engine work (the bound); mid-step speeds make the discrete update close
    assert abs(nedc.audit_residual) < 0.005
    a = nedc.audit
    for k in ("accessory_loss_j", "tc_loss_j", "cvt_loss_j", "brake_energy_j", "road_load_work_j"):
        assert a[k] >= 0.0, k  # every sink takes energy out
    assert 0.05 < a["engine_work_positive_j"] / a["fuel_energy_j"] < 0.40  # a plausible SI engine efficiency


def test_nedc_trace_within_tolerance(nedc):
    assert nedc.trace["within_tolerance"], nedc.trace  # NEDC: +-2 km/h, +-1 s
    assert nedc.distance_km == pytest.approx(get_cycle("nedc").distance_km, rel=0.01)  # the car drove the cycle


def test_cruise_holds_speed_tighter_than_driver(car, implementation):
    cruise = simulate(car, get_cycle("const90"), "cruise", implementation=implementation)
    driver = simulate(car, get_cycle("const90"), "driver", implementation=implementation)
    assert cruise.trace["max_abs_deviation_kmh"] < 0.1
    assert driver.trace["rms_deviation_kmh"] < 2.0


def test_tcc_locks_at_20_and_unlocks_at_15(nedc):
    s = nedc.series
    v, locked = s["vehicle_speed_kmh"].to_numpy(), s["tcc_locked"].to_numpy() > 0.5
    lock_on = np.flatnonzero(np.diff(locked.astype(int)) == 1) + 1
    lock_off = np.flatnonzero(np.diff(locked.astype(int)) == -1) + 1
    # each ECE-15 climbs past 20 km/h twice (to 32 and 50 km/h; the 15 km/h hill stays unlocked), EUDC once
    assert len(lock_on) == 9 and len(lock_off) >= 8
    # the step that locks is the first at or above 20 km/h; the one that unlocks the first below 15
    assert (v[lock_on] >= 20.0).all() and (v[lock_on - 1] < 20.0).all()
    assert (v[lock_off] < 15.0).all() and (v[lock_off - 1] >= 15.0).all()
    assert not locked[v < 14.0].any() and locked[v > 21.0].all()


def test_fuel_cut_on_overrun(nedc):
    s = nedc.series
    overrun = (s["throttle_pct"] <= 0) & (s["engine_speed_rpm"] > 1100)
    assert overrun.any() and (s.loc[overrun, "fuel_rate_lph"] == 0).all()


def test_negative_cvt_torque_on_overrun(nedc):
    s = nedc.series
    braking = s["cvt_input_torque_nm"] < 0
    assert braking.any() and (s.loc[braking, "cvt_loss_nm"] > 0).all()  # the loss stays positive (VECTO)


def test_variogram_is_keyed_by_throttle_and_minimises_fuel(car):
    """Eq. 46: the table is over vehicle speed x throttle opening. Brute force: for a demanded
    power, find on a 10x finer ratio grid the cheapest engine point meeting the drivability limits
    and its throttle alpha*; the table at (u, alpha*) must give an engine speed whose fuel for that
    power is within 0.5 % of the best (the coarse grid's resolution). Checked at part load, where
    the optimum lies inside the limits; where it sits on the torque reserve (one throttle for a
    range of powers) a throttle-keyed table cannot hold it, and the generator's rule is stated in
    ``benchkit.sim.variogram``."""
    sch = car.schedule
    eng = car.engine
    assert sch.axis == "throttle_pct"
    fine = np.linspace(car.ratio_min, car.ratio_max, 1200)
    checked = 0
    for v in (40.0, 60.0, 90.0, 120.0):
        for share in (2.0, 5.0, 10.0, 15.0, 20.0, 30.0):
            power = share / 100 * car.force_available_n(v / 3.6) * v / 3.6
            n, t_e, fuel = evaluate_ratios(fine, v, power, engine=eng, cvt_loss=car.cvt_loss,
                                           wheel_radius_m=car.wheel_radius_m, final_drive_ratio=car.final_drive_ratio)
            t_max = np.interp(n, eng.speeds_rpm, eng.max_torque_nm)
            t_mot = np.interp(n, eng.speeds_rpm, eng.motoring_torque_nm)
            ok = (n >= 1200) & (n <= eng.max_speed_rpm) & (t_e <= (1 - 0.1 * (1 - share / 100)) * t_max)
            assert ok.any()
            k_best = np.flatnonzero(ok)[np.argmin(fuel[ok])]
            alpha = 100.0 * (t_e[k_best] - t_mot[k_best]) / (t_max[k_best] - t_mot[k_best])  # Eq. 1 inverted
            if alpha > 75.0 or t_e[k_best] > 0.97 * (1 - 0.1 * (1 - share / 100)) * t_max[k_best]:
                continue  # on or near the torque reserve (on this engine from about 75 % throttle)
            chosen_n = sch.target_input_speed(v, alpha)
            k = int(np.argmin(np.abs(n - chosen_n)))
            assert fuel[k] <= fuel[k_best] * 1.005, (v, share, alpha, chosen_n, n[k_best])
            checked += 1
    assert checked >= 12, checked  # most part-load points are checked, not skipped


def test_constant_speed_fuel_matches_a_hand_calculation(car, implementation):
    """90 km/h in cruise control, computed here from the equations with independent lookups
    (scipy for the engine and schedule tables, the map artefact's own lookup for the CVT):
    road load (Eq. 47) -> wheel torque -> CVT input torque with the map's loss at that torque
    (Eq. 43-45) -> engine torque with accessories (Eq. 36) -> throttle (Eq. 1) -> target ratio
    from the schedule at that throttle (Eq. 46, 4, 16), iterated to its fixed point -> fuel map
    (Eq. 5). Within 0.5 %: the run's speed wobble and its 300 s average, not the equations; a
    10 % road-load error or a schedule looked up by pedal moves the figure by more."""
    from scipy.interpolate import RegularGridInterpolator

    v_kmh = 90.0
    v = v_kmh / 3.6
    r, i0, eng, sch = car.wheel_radius_m, car.final_drive_ratio, car.engine, car.schedule
    f_road = 144.2 + 0.0371 * v_kmh ** 2  # Eq. 47 as read for the paper car (f1 = 0)
    fuel_map = RegularGridInterpolator((eng.fuel_speeds_rpm, eng.fuel_torques_nm), np.array(eng.fuel_g_per_s))
    table = RegularGridInterpolator((sch.vehicle_speeds_kmh, sch.throttles_pct), np.array(sch.input_speed_rpm))
    ratio = 1.0
    for _ in range(200):  # the TCU's fixed point: throttle -> target ratio -> throttle
        n = v * ratio * i0 / r * 30.0 / np.pi
        t_out = f_road * r / (ratio * i0)
        t_in = t_out
        for _ in range(50):  # T_in = T_out + L(i, n, T_in)
            t_in = t_out + car.cvt_loss(ratio, n, t_in)
        t_e = t_in + (4.0 + 6.0 * n / 6000.0)  # the preset's accessory line, Eq. 36
        t_max, t_mot = np.interp(n, eng.speeds_rpm, eng.max_torque_nm), np.interp(n, eng.speeds_rpm, eng.motoring_torque_nm)
        alpha = 100.0 * (t_e - t_mot) / (t_max - t_mot)
        n_target = float(table([[v_kmh, alpha]])[0])
        new = min(car.ratio_max, max(car.ratio_min, n_target * 0.377 * r / (v_kmh * i0)))  # Eq. 4, 16
        if abs(new - ratio) < 1e-10:
            break
        ratio = 0.5 * (ratio + new)
    fuel_gps = float(fuel_map([[n, t_e]])[0])
    hand = fuel_gps * 3600.0 / 1000.0 / car.fuel_density_kg_per_l / v_kmh * 100.0
    r_sim = simulate(car, get_cycle("const90"), "cruise", implementation=implementation)
    assert r_sim.l_per_100km == pytest.approx(hand, rel=0.005), (r_sim.l_per_100km, hand, ratio, alpha)
    steady = r_sim.series.iloc[len(r_sim.series) // 2:]
    assert steady["ratio"].mean() == pytest.approx(ratio, rel=0.005)
    assert steady["throttle_pct"].mean() == pytest.approx(alpha, abs=0.5)


@pytest.mark.parametrize("standstill", [("drive", 0.0), ("neutral", 6.0)])
def test_idle_fuel_at_standstill_is_the_fuel_map_at_the_stated_load(car, implementation, standstill):
    """NEDC's first 11 s stand still with the brake held. ``neutral``: the engine idles against
    the stated drag at the pump; ``drive``: against the stalled converter, c(0) n² (Eq. 10).
    Either way the idle fuel is the fuel map at idle speed and that load plus accessories (Eq. 36)."""
    from dataclasses import replace

    from scipy.interpolate import RegularGridInterpolator

    from benchkit.sim.model import Standstill

    mode, drag = standstill
    r = simulate(replace(car, standstill=Standstill(mode, drag)), get_cycle("nedc"), "driver",
                 implementation=implementation)
    s = r.series
    idle = s[(s["time_s"] > 6.0) & (s["time_s"] < 9.5)]  # settled; the driver looks 1 s ahead of the 11 s launch
    eng, tc = car.engine, car.torque_converter
    n = 750.0
    pump = drag if mode == "neutral" else tc.pump_coeff[0] * n * n  # Eq. 10 at SR = 0
    load = pump + 4.0 + 6.0 * n / 6000.0
    fuel_map = RegularGridInterpolator((eng.fuel_speeds_rpm, eng.fuel_torques_nm), np.array(eng.fuel_g_per_s))
    want_lph = float(fuel_map([[n, load]])[0]) * 3.6 / car.fuel_density_kg_per_l
    assert idle["engine_speed_rpm"].to_numpy() == pytest.approx(n, abs=2.0)  # the idle controller holds 750
    assert idle["fuel_rate_lph"].to_numpy() == pytest.approx(want_lph, rel=0.01)  # 1 %: the idle speed's wobble


def test_piecewise_and_interpolated_both_run(maps, implementation):
    for method in ("piecewise", "interpolated"):
        car = paper_car(MapLookup(maps, method).torque_loss_nm)
        r = simulate(car, get_cycle("eudc"), "driver", implementation=implementation)
        assert np.isfinite(r.l_per_100km) and r.l_per_100km > 0 and abs(r.audit_residual) < 0.005


def test_coarse_time_step_is_refused(car):
    # at 1 s the idle controller overshoots (UDDS, 518 s: 15 -> 84 km/h in one step); refuse it
    with pytest.raises(ValueError, match="dt_s"):
        simulate(car, get_cycle("udds"), "driver", dt_s=1.0)
