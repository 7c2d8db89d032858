"""The independent virtual drum writes contract drum folders; its car's physics checked by hand.

Reference values are computed here from the numbers the car states (``benchkit.virtual.car``'s
docstring, written to ``vehicle.json``) and the folder's own CSVs, not from the drum's code.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import RegularGridInterpolator
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from benchkit.io.drum import OPTIONAL_CHANNELS, REQUIRED_CHANNELS, read_drum_folder
from benchkit.io.vehicle import read_vehicle
from benchkit.virtual.drum import DrumConfig, DrumEffects, write_drum_folder
from benchkit.virtual.truth import PaperLikeTruth

CONDITIONS = (("nedc", "driver"), ("hwfet", "driver"), ("const90", "cruise"), ("const60", "driver"))
SECTION3_KEYS = ("name", "curb_mass_kg", "payload_kg", "wheel_radius_m", "final_drive_ratio", "ratio_min", "ratio_max",
                 "road_load", "inertia_kgm2", "n_wheels", "tcc_lock_kmh", "tcc_unlock_kmh", "idle_speed_rpm",
                 "standstill", "fuel_density_kg_per_l", "engine", "cvt_schedule", "torque_converter")


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    folder = tmp_path_factory.mktemp("drum") / "clean"
    write_drum_folder(DrumConfig(conditions=CONDITIONS), folder)
    return folder


def _log(folder, condition, mode):
    tests = pd.read_csv(folder / "tests.csv")
    row = tests[(tests.condition == condition) & (tests["mode"] == mode)].iloc[0]
    return pd.read_csv(folder / row.file)


def _grid(folder, file, index, columns, values):
    g = pd.read_csv(folder / file).pivot(index=index, columns=columns, values=values)
    interp = RegularGridInterpolator((g.index.to_numpy(float), g.columns.to_numpy(float)), g.to_numpy(float))
    return lambda x, y: interp(np.column_stack([np.clip(x, g.index.min(), g.index.max()),
                                                np.clip(y, g.columns.min(), g.columns.max())]))


# --- the folder follows the contract -------------------------------------------------------------

def test_contract_folder_reads_cleanly(clean):
    d = read_drum_folder(clean)
    assert len(d.tests) == len(CONDITIONS) and d.excluded == [] and d.warnings == []
    truth = json.loads((clean / "virtual_truth.json").read_text())
    for log, t in zip(d.tests, truth["tests"]):
        # the noisy log's L/100 km is the noise-free one's, up to 1 % fuel-rate noise over >= 6000 samples
        assert log.l_per_100km == pytest.approx(t["l_per_100km"], rel=0.003)
        assert 69.0 <= log.channels["oil_temp_c"][0] <= 85.5  # each test starts in the paper's oil range


def test_vehicle_json_has_every_section3_key_and_reads(clean):
    doc = json.loads((clean / "vehicle.json").read_text())
    assert set(SECTION3_KEYS) <= set(doc)
    spec, _ = read_vehicle(clean / "vehicle.json")  # benchkit's own reader accepts it, files found
    assert spec.test_mass_kg == 1681.0 and (spec.ratio_min, spec.ratio_max) == (0.378, 2.631)
    assert doc["road_load"] == {"f0_n": 144.2, "f1_n_per_kmh": 0.0, "f2_n_per_kmh2": 0.0371}
    assert doc["standstill"] == {"mode": "drive"}
    sched = pd.read_csv(clean / "cvt_schedule.csv")
    assert list(sched.columns) == ["vehicle_speed_kmh", "throttle_pct", "input_speed_rpm"]
    assert sched.throttle_pct.between(0, 100).all()
    fm = pd.read_csv(clean / "engine_fuel_map.csv")
    assert list(fm.columns) == ["speed_rpm", "torque_nm", "fuel_g_per_s"]
    assert (fm.torque_nm <= 0).any() and len(fm) == fm.speed_rpm.nunique() * fm.torque_nm.nunique()  # full grid
    fl = pd.read_csv(clean / "engine_full_load.csv")
    assert (fl.motoring_torque_nm < 0).all()
    # 249 kW by torque: the full-load curve's peak power
    assert (fl.speed_rpm * math.pi / 30 * fl.max_torque_nm).max() / 1000 == pytest.approx(249.0, rel=1e-4)


def test_logs_have_the_contract_columns_at_10_hz(clean):
    for cond, mode in CONDITIONS:
        log = _log(clean, cond, mode)
        assert set(log.columns) == set(REQUIRED_CHANNELS) | {"distance_km", "tcc_locked"}
        assert set(log.columns) - set(REQUIRED_CHANNELS) <= set(OPTIONAL_CHANNELS)
        assert np.allclose(np.diff(log.time_s), 0.1, atol=1e-6) and log.time_s.iloc[0] == 0.0


def test_constant_speed_tests_start_at_speed_and_hold_it(clean):
    for cond, mode in (("const90", "cruise"), ("const60", "driver")):
        log = _log(clean, cond, mode)
        v = float(cond[5:])
        assert log.time_s.iloc[-1] >= 300.0
        # the noise on the speed channel is 0.05 km/h; the car itself holds the set speed within 0.2 km/h
        assert (log.vehicle_speed_kmh - v).abs().max() < 0.4
        assert log.tcc_locked.all()


def test_cycles_follow_the_trace_and_the_distance(clean):
    # the test may use benchkit's cycles; the drum reads the files itself
    from benchkit.sim.cycles import get_cycle

    for cond in ("nedc", "hwfet"):
        log = _log(clean, cond, "driver")
        cyc = get_cycle(cond)
        assert log.time_s.iloc[-1] == pytest.approx(cyc.duration_s, abs=0.05)
        # cycle tolerance: within 2 km/h of the trace at some time within 1 s (+ the 0.05 km/h sensor noise)
        ref = np.interp(log.time_s, cyc.time_s, cyc.speed_kmh)
        lo = minimum_filter1d(ref, 21, mode="nearest") - 2.15
        hi = maximum_filter1d(ref, 21, mode="nearest") + 2.15
        assert ((log.vehicle_speed_kmh >= lo) & (log.vehicle_speed_kmh <= hi)).all(), cond
        assert log.distance_km.iloc[-1] == pytest.approx(cyc.distance_km, rel=0.01)


# --- the car's physics, by hand ------------------------------------------------------------------

def test_steady_90_power_balance(clean):
    """Engine power = road-load power + CVT loss power + accessory power at steady 90 km/h.

    Road load 144.2 + 0.0371 u² N, accessory 4 + 6 n/6000 N·m, CVT loss from the rig's truth
    unit at the bench's 80 °C (no hidden effect) at the CVT input torque T_e - T_acc. Tolerance
    0.2 % of the engine power: the logged means carry the sensors' noise (1 N·m / sqrt(6000)) and
    the ratio's 4 digits; the drum's tabulated loss is within 0.03 N·m of the truth.
    """
    log = _log(clean, "const90", "cruise")
    u, n, t_e, i = (log[c].mean() for c in ("vehicle_speed_kmh", "engine_speed_rpm", "engine_torque_nm", "cvt_ratio"))
    w = n * math.pi / 30.0
    t_acc = 4.0 + 6.0 * n / 6000.0
    t_in = t_e - t_acc
    loss = t_in * (1.0 - PaperLikeTruth().efficiency(i, n, t_in, 80.0))
    road_w = (144.2 + 0.0371 * u * u) * u / 3.6
    assert t_e * w == pytest.approx(road_w + loss * w + t_acc * w, rel=0.002)
    # locked converter: engine speed = CVT input speed, Eq. 4 with final drive 5.6 and r = 0.33 m
    assert n == pytest.approx(u * 5.6 * i / (0.377 * 0.33), rel=0.001)


def test_throttle_map_tcu_and_fuel_map_at_the_logged_point(clean):
    """At steady speed: T_e = T_M + alpha/100 (T_max - T_M) (the contract's default throttle map); the
    engine runs the cvt_schedule's input speed at the logged THROTTLE (Eq. 46, no hidden effect),
    unless the ratio range holds it; the fuel rate is the fuel map's at the logged (n, T_e)."""
    fl = pd.read_csv(clean / "engine_full_load.csv")
    tcu = _grid(clean, "cvt_schedule.csv", "vehicle_speed_kmh", "throttle_pct", "input_speed_rpm")
    fuel = _grid(clean, "engine_fuel_map.csv", "speed_rpm", "torque_nm", "fuel_g_per_s")
    for cond, mode in (("const90", "cruise"), ("const60", "driver")):
        log = _log(clean, cond, mode)
        u, n, t_e, a, i, q = (log[c].mean() for c in ("vehicle_speed_kmh", "engine_speed_rpm", "engine_torque_nm",
                                                      "throttle_pct", "cvt_ratio", "fuel_rate_lph"))
        tm = np.interp(n, fl.speed_rpm, fl.motoring_torque_nm)
        tx = np.interp(n, fl.speed_rpm, fl.max_torque_nm)
        assert t_e == pytest.approx(tm + a / 100.0 * (tx - tm), abs=0.1)  # 0.1 N·m: noise of the mean, throttle's 2 digits
        assert 0.378 < i < 2.631  # inside the range: the schedule decides
        assert n == pytest.approx(tcu(u, a)[0], rel=0.002)
        assert q == pytest.approx(fuel(n, t_e)[0] * 3.6 / 0.745, rel=0.002)  # 1 % noise per sample, averaged


def test_fuel_follows_the_map_and_is_cut_on_overrun(clean):
    log = _log(clean, "nedc", "driver")
    fuel = _grid(clean, "engine_fuel_map.csv", "speed_rpm", "torque_nm", "fuel_g_per_s")
    firing = log.fuel_rate_lph > 0
    model = fuel(log.engine_speed_rpm[firing], log.engine_torque_nm[firing]) * 3.6 / 0.745
    # the logged torque and speed carry 1 N·m and 2 r/min of noise: the map at the noisy point agrees on average
    assert log.fuel_rate_lph[firing].sum() == pytest.approx(model.sum(), rel=0.01)
    cut = (log.throttle_pct == 0) & (log.engine_speed_rpm > 1110)
    assert cut.sum() > 100 and (log.fuel_rate_lph[cut] == 0).all()
    assert (log.fuel_rate_lph[log.throttle_pct > 0] > 0).all()


@pytest.mark.parametrize("mode, load_nm", [("drive", (750.0 / 155.0) ** 2), ("neutral", 5.0)])
def test_standstill_idles_against_the_stated_load(mode, load_nm, tmp_path):
    """Standing with the brake held: the engine idles at 750 r/min against the stalled converter's pump
    torque (n / K(0))², K(0) = 155 (drive), or the 5 N·m drag (neutral), plus the accessory 4.75 N·m;
    the fuel is the map's at that point."""
    folder = tmp_path / mode
    write_drum_folder(DrumConfig(conditions=(("eudc", "driver"),), standstill=mode), folder)
    assert json.loads((folder / "vehicle.json").read_text())["standstill"]["mode"] == mode
    log = _log(folder, "eudc", "driver")
    still = (log.time_s > 5) & (log.time_s < 19)  # EUDC stands for its first 20 s
    assert log.vehicle_speed_kmh[still].max() < 0.3
    assert log.engine_speed_rpm[still].mean() == pytest.approx(750.0, abs=2.0)
    t_e = log.engine_torque_nm[still].mean()
    assert t_e == pytest.approx(load_nm + 4.0 + 6.0 * 750.0 / 6000.0, abs=0.3)  # the idle controller's P offset
    fuel = _grid(folder, "engine_fuel_map.csv", "speed_rpm", "torque_nm", "fuel_g_per_s")
    assert log.fuel_rate_lph[still].mean() == pytest.approx(fuel(750.0, t_e)[0] * 3.6 / 0.745, rel=0.01)


def test_tabulated_loss_is_the_rigs_truth():
    from benchkit.virtual.cvt_loss import CvtLoss, truth_loss_nm

    rng = np.random.default_rng(3)
    loss = CvtLoss()
    for _ in range(300):
        i, n, t, th = rng.uniform(0.378, 2.631), rng.uniform(500, 6000), rng.uniform(-150, 400), rng.uniform(60, 110)
        ref = float(truth_loss_nm(i, n, t, th))
        assert loss.base(i, n, t, th) == pytest.approx(ref, abs=0.03, rel=0.002)


# --- hidden effects ------------------------------------------------------------------------------

def _one(tmp_path, cond, **effects):
    folder = tmp_path / ("-".join(effects) or "clean")
    r = write_drum_folder(DrumConfig(effects=DrumEffects(**effects), conditions=((cond, "cruise"),)), folder)
    return r["truth"][0], _log(folder, cond, "cruise"), folder


def test_engine_map_effect_is_its_stated_factor(tmp_path):
    t, log, _ = _one(tmp_path, "const90", engine_map=0.05)
    n = log.engine_speed_rpm.mean()
    w = min(1.5, max(0.5, 1.6 - n / 4000.0))  # the stated w(n)
    assert t["effect_pct"] == pytest.approx(100 * 0.05 * w, abs=0.05)


def test_road_load_effect_moves_fuel_with_the_extra_power(tmp_path):
    t, log, _ = _one(tmp_path, "const90", road_load=0.08)
    u = 90.0
    extra_w = (0.08 * (144.2 + 0.0371 * u * u) + 0.08 * 144.2 * math.sqrt(u / 50.0)) * u / 3.6
    engine_w = (log.engine_torque_nm * log.engine_speed_rpm * math.pi / 30).mean() - extra_w  # before the effect
    share = 100 * extra_w / engine_w  # 9 % more power; fuel rises less (BSFC falls with load)
    assert 0.4 * share < t["effect_pct"] < share


def test_ratio_tracking_runs_a_table_other_than_the_written_one(tmp_path):
    t, log, folder = _one(tmp_path, "const60", ratio_tracking=0.15)
    tcu = _grid(folder, "cvt_schedule.csv", "vehicle_speed_kmh", "throttle_pct", "input_speed_rpm")
    n, a = log.engine_speed_rpm.mean(), log.throttle_pct.mean()
    assert n == pytest.approx(1.15 * tcu(60.0, a)[0], rel=0.003)  # g(60 km/h) = 1
    assert t["effect_pct"] > 2.0  # revving 15 % higher at light load costs fuel


def test_oil_and_speed_interpolation_effects_follow_the_loss(tmp_path):
    """The fuel moves the way the loss moves: hotter oil than the bench's 80 °C loses less; at an
    engine speed below its band's bench speed the amplified speed law loses less."""
    t, log, _ = _one(tmp_path, "const120", oil_temperature=8.0)
    assert log.oil_temp_c.mean() > 82.0 and t["effect_pct"] < -1.0
    t, log, _ = _one(tmp_path, "const90", speed_interpolation=8.0)
    assert 1750 < log.engine_speed_rpm.mean() < 2000  # band 2000 r/min, below its bench speed
    assert t["effect_pct"] < -0.5


def test_effects_are_hidden_from_the_written_car(tmp_path, clean):
    _, _, folder = _one(tmp_path, "const60", engine_map=0.05, road_load=0.05, ratio_tracking=0.1)
    for f in ("vehicle.json", "cvt_schedule.csv", "engine_fuel_map.csv", "engine_full_load.csv"):
        assert (folder / f).read_bytes() == (clean / f).read_bytes()


@pytest.mark.parametrize("effect, size, sign", [("engine_map", 0.05, 1), ("road_load", 0.08, 1),
                                                ("ratio_tracking", 0.15, 1), ("speed_interpolation", 8.0, 0)])
def test_each_effect_moves_fuel_and_scales(effect, size, sign, tmp_path):
    pct = []
    for s in (size, 2 * size):
        r = write_drum_folder(DrumConfig(effects=DrumEffects(**{effect: s}), conditions=(("eudc", "driver"),)),
                              tmp_path / f"{effect}{s}")
        pct.append(r["truth"][0]["effect_pct"])
    if sign:  # more fuel: a thirstier engine, more road load, a TCU revving higher
        assert pct[0] > 0.3
    # speed_interpolation's sign depends on where in its band the engine runs: only its size is fixed
    assert abs(pct[0]) > 0.15 and abs(pct[1]) > 1.5 * abs(pct[0])  # on, growing with its size


# --- determinism and the command -----------------------------------------------------------------

def test_same_seed_same_folder(clean, tmp_path):
    write_drum_folder(DrumConfig(conditions=CONDITIONS), tmp_path / "again")
    assert (tmp_path / "again" / "tests.csv").read_bytes() == (clean / "tests.csv").read_bytes()
    for f in (clean / "tests").iterdir():
        assert (tmp_path / "again" / "tests" / f.name).read_bytes() == f.read_bytes()
    for seed in (7, 8):  # another seed: other noise and oil start temperatures
        write_drum_folder(DrumConfig(conditions=CONDITIONS[2:3], seed=seed), tmp_path / f"seed{seed}")
    logs = [(tmp_path / f"seed{s}" / "tests" / "const90_cruise_1.csv").read_bytes() for s in (7, 8)]
    assert logs[0] != logs[1]


def test_never_overwrites(clean):
    with pytest.raises(FileExistsError):
        write_drum_folder(DrumConfig(conditions=CONDITIONS), clean)


def test_bad_config_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="no cycle 'nowhere'"):
        write_drum_folder(DrumConfig(conditions=(("nowhere", "driver"),)), tmp_path / "x")
    with pytest.raises(ValueError, match="standstill"):
        DrumConfig(standstill="park")
    assert not (tmp_path / "x").exists()


def test_sample_drum_command(tmp_path):
    from typer.testing import CliRunner

    from benchkit.cli import app

    r = CliRunner().invoke(app, ["sample-drum", "--out", str(tmp_path / "d"), "--effect", "engine_map=0.05", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["tests"] == 8 and out["effects"]["engine_map"] == 0.05
    assert all(t["effect_pct"] > 3.0 for t in out["truth"])  # a 5 % fuel bias shows as > 3 % everywhere
    bad = CliRunner().invoke(app, ["sample-drum", "--out", str(tmp_path / "e"), "--effect", "gremlins=1"])
    assert bad.exit_code == 2 and "unknown effect" in bad.stderr
    bad = CliRunner().invoke(app, ["sample-drum", "--out", str(tmp_path / "f"), "--standstill", "park"])
    assert bad.exit_code == 2 and "--standstill must be one of drive, neutral" in bad.stderr
    assert not (tmp_path / "f").exists()
