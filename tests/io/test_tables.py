"""The contract's small tables: the ratio schedule names its axis, the throttle map is checked."""

from __future__ import annotations

import pytest

from benchkit.io.errors import InputError
from benchkit.io.tables import read_schedule_table, read_throttle_map
from benchkit.io.vehicle import parse_vehicle


def _schedule(tmp_path, axis="throttle_pct", rows=None):
    rows = rows or [(0, 0, 800), (0, 100, 800), (100, 0, 1500), (100, 100, 3000)]
    p = tmp_path / "cvt_schedule.csv"
    p.write_text(f"vehicle_speed_kmh,{axis},input_speed_rpm\n" + "".join(f"{a},{b},{c}\n" for a, b, c in rows))
    return p


@pytest.mark.parametrize("axis", ["throttle_pct", "pedal_pct"])
def test_a_schedule_is_read_by_its_axis(tmp_path, axis):
    t = read_schedule_table(_schedule(tmp_path, axis))
    assert t.axis == axis and t.axis_pct == [0.0, 100.0] and t.input_speed_rpm == [[800.0, 800.0], [1500.0, 3000.0]]


def test_a_schedule_with_another_axis_is_refused_naming_file_and_column(tmp_path):
    p = _schedule(tmp_path, "load_pct")
    with pytest.raises(InputError, match=r"cvt_schedule.csv \(channel 'load_pct'\): .*throttle_pct or pedal_pct"):
        read_schedule_table(p)


def test_a_throttle_outside_0_100_is_refused(tmp_path):
    p = _schedule(tmp_path, rows=[(0, 0, 800), (0, 120, 800), (100, 0, 1500), (100, 120, 3000)])
    with pytest.raises(InputError, match=r"row 2, channel 'throttle_pct'\): throttle_pct 120 is outside 0..100"):
        read_schedule_table(p)


def test_a_schedule_that_is_not_a_full_grid_is_refused(tmp_path):
    p = _schedule(tmp_path, rows=[(0, 0, 800), (0, 100, 800), (100, 0, 1500)])
    with pytest.raises(InputError, match="not a full grid"):
        read_schedule_table(p)


def test_a_throttle_map_must_not_fall_as_the_throttle_opens(tmp_path):
    p = tmp_path / "throttle.csv"
    p.write_text("speed_rpm,throttle_pct,torque_nm\n1000,0,-20\n1000,100,150\n2000,0,-30\n2000,50,120\n2000,100,110\n"
                 "1000,50,90\n")
    with pytest.raises(InputError, match="falls as the throttle opens at speed_rpm 2000"):
        read_throttle_map(p)
    p.write_text("speed_rpm,throttle_pct,torque_nm\n1000,0,-20\n1000,100,150\n2000,0,-30\n2000,100,170\n")
    assert read_throttle_map(p) == ([1000.0, 2000.0], [0.0, 100.0], [[-20.0, 150.0], [-30.0, 170.0]])


_CAR = {"curb_mass_kg": 1500, "wheel_radius_m": 0.3, "final_drive_ratio": 5.0, "ratio_min": 0.4, "ratio_max": 2.5,
        "road_load": {"f0_n": 100, "f2_n_per_kmh2": 0.03},
        "inertia_kgm2": {"engine": 0.2, "cvt_input": 0.05, "cvt_output": 0.08, "wheel": 1.0},
        "engine": {"fuel_map": "f.csv", "full_load": "l.csv"}}


def test_vehicle_standstill_modes():
    assert parse_vehicle(_CAR).standstill.mode == "drive"  # the contract's default
    v = parse_vehicle({**_CAR, "standstill": {"mode": "neutral", "drag_torque_nm": 5.0}})
    assert (v.standstill.mode, v.standstill.drag_torque_nm) == ("neutral", 5.0)
    with pytest.raises(InputError, match="standstill"):
        parse_vehicle({**_CAR, "standstill": {"mode": "park"}})
    with pytest.raises(InputError, match="drag_torque_nm"):
        parse_vehicle({**_CAR, "standstill": {"mode": "neutral"}})
