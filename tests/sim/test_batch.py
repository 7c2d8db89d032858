"""A vectorised batch reproduces the single runs it stands for, variant by variant."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from benchkit.maps import MapLookup
from benchkit.sim.batch import simulate_batch
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.presets import paper_car


@pytest.fixture(scope="module")
def setup(sim_maps):
    maps = sim_maps
    look = {b: MapLookup(maps, "piecewise", bound=b).torque_loss_nm for b in ("mean", "lower", "upper")}
    return paper_car(look["mean"]), look


def test_batch_matches_single_runs(setup, implementation):
    car, look = setup
    cyc = get_cycle("udc")
    masses = np.array([car.mass_kg, car.mass_kg + 250.0, car.mass_kg])
    i0s = np.array([car.final_drive_ratio, car.final_drive_ratio, 6.2])
    blend = np.array([0.0, 0.0, 0.0])
    batch = simulate_batch(car, cyc, "driver", mass_kg=masses, final_drive_ratio=i0s, loss_blend=blend,
                           implementation=implementation)
    for j in range(3):
        single = simulate(replace(car, mass_kg=masses[j], final_drive_ratio=i0s[j]), cyc, "driver")
        # the same loop: compiled or plain Python, only floating-point rounding may differ
        assert batch["l_per_100km"][j] == pytest.approx(single.l_per_100km, rel=1e-9)
        assert batch["distance_km"][j] == pytest.approx(single.distance_km, rel=1e-9)
    assert batch["l_per_100km"][1] > batch["l_per_100km"][0]  # heavier car, more fuel


def test_batch_blends_between_bound_maps(setup):
    car, look = setup
    cyc = get_cycle("eudc")
    b = simulate_batch(car, cyc, "driver", loss_blend=np.array([-1.0, 0.0, 1.0]), lower_loss=look["lower"],
                       upper_loss=look["upper"])
    lo = simulate(replace(car, cvt_loss=look["lower"]), cyc, "driver").l_per_100km
    hi = simulate(replace(car, cvt_loss=look["upper"]), cyc, "driver").l_per_100km
    assert b["l_per_100km"][0] == pytest.approx(lo, rel=1e-9) and b["l_per_100km"][2] == pytest.approx(hi, rel=1e-9)
    assert b["l_per_100km"][0] <= b["l_per_100km"][1] <= b["l_per_100km"][2]


def test_batch_reproduces_the_energy_audit_and_the_new_parameters(setup):
    car, look = setup
    cyc = get_cycle("udc")
    from benchkit.sim.road import RoadLoad
    from benchkit.sim.schedule import SpeedSchedule

    b = simulate_batch(car, cyc, "driver", ratio_min=np.array([car.ratio_min, 0.5]),
                       ratio_max=np.array([car.ratio_max, 2.2]), schedule_speed_scale=np.array([1.0, 1.1]),
                       road_load_scale=np.array([1.0, 1.2]))
    s = car.schedule
    variant = replace(car, ratio_min=0.5, ratio_max=2.2, road=RoadLoad(1.2 * car.road.f0_n, 1.2 * car.road.f1_n_per_kmh,
                                                                        1.2 * car.road.f2_n_per_kmh2),
                      schedule=SpeedSchedule(s.vehicle_speeds_kmh, s.throttles_pct,
                                             [[1.1 * x for x in row] for row in s.input_speed_rpm], axis=s.axis))
    for j, dl in enumerate((car, variant)):
        single = simulate(dl, cyc, "driver")
        # same equations in the same order; the schedule factor is applied after the bilinear
        # lookup here and before it in the single run, so agreement is to rounding, not bitwise
        assert b["l_per_100km"][j] == pytest.approx(single.l_per_100km, rel=1e-9)
        for k, val in single.audit.items():
            assert b[k][j] == pytest.approx(val, rel=1e-9, abs=1e-3), k  # 1 mJ: far below any audit term
        assert b["audit_residual"][j] == pytest.approx(single.audit_residual, abs=1e-9)
        assert b["seconds_outside_tolerance"][j] == single.trace["seconds_outside_tolerance"]
    # the energy balance closes to the single run's tolerance (tests/sim/test_forward_model.py)
    assert np.all(np.abs(b["audit_residual"]) < 0.005)
    assert b["l_per_100km"][1] > b["l_per_100km"][0]  # 20 % more road load and a faster engine: more fuel


def test_a_variant_does_not_depend_on_its_batch_mates(setup):
    """Bit for bit: the sweep's backends chunk variants differently and must agree exactly."""
    car, look = setup
    cyc = get_cycle("eudc")
    masses, blends = np.array([1500.0, 1681.0, 1900.0, 2100.0]), np.array([-1.0, 0.0, 0.5, 1.0])
    kw = {"lower_loss": look["lower"], "upper_loss": look["upper"]}
    together = simulate_batch(car, cyc, "driver", mass_kg=masses, loss_blend=blends, **kw)
    for j in range(4):
        alone = simulate_batch(car, cyc, "driver", mass_kg=masses[j:j + 1], loss_blend=blends[j:j + 1], **kw)
        pd.testing.assert_frame_equal(alone.reset_index(drop=True), together.iloc[[j]].reset_index(drop=True),
                                      check_exact=True)


def test_threads_give_the_same_numbers_bit_for_bit(setup):
    """The threaded kernel runs each variant with the serial loop's code: only the wall time differs."""
    car, look = setup
    cyc = get_cycle("udc")
    kw = {"mass_kg": np.linspace(1400.0, 2100.0, 7), "loss_blend": np.linspace(-1.0, 1.0, 7),
          "lower_loss": look["lower"], "upper_loss": look["upper"]}
    serial = simulate_batch(car, cyc, "driver", **kw)
    threaded = simulate_batch(car, cyc, "driver", threads=2, **kw)
    pd.testing.assert_frame_equal(serial, threaded, check_exact=True)


def test_batch_rejects_an_empty_ratio_range(setup):
    car, _ = setup
    with pytest.raises(ValueError, match="variant 1: ratio_min 2.5 must be below ratio_max 2.4"):
        simulate_batch(car, get_cycle("udc"), ratio_min=np.array([0.4, 2.5]), ratio_max=np.array([2.6, 2.4]))


def test_threaded_batch_picks_a_fork_safe_layer_and_workers_still_fork(setup, tmp_path):
    """After a threaded batch, the processes backend must still fork working children: numba's
    default pick on Linux (GNU OpenMP) kills a child forked after its threads started."""
    import pickle
    import subprocess
    import sys
    import textwrap

    (tmp_path / "car.pkl").write_bytes(pickle.dumps(setup[0]))
    code = textwrap.dedent(f"""
        import multiprocessing as mp
        import pickle
        import numba
        import numpy as np
        from benchkit.sim.batch import simulate_batch
        from benchkit.sim.cycles import get_cycle

        car = pickle.loads(open({str(tmp_path / "car.pkl")!r}, "rb").read())
        cyc = get_cycle("udc")
        a = simulate_batch(car, cyc, mass_kg=np.array([1500.0, 1700.0, 1900.0]), threads=2)
        print("layer", numba.threading_layer())

        def child(q):
            b = simulate_batch(car, cyc, mass_kg=np.array([1500.0, 1700.0, 1900.0]), threads=2)
            q.put(float(b["l_per_100km"].sum()))

        q = mp.get_context("fork").Queue()
        p = mp.get_context("fork").Process(target=child, args=(q,))
        p.start()
        p.join(120)
        print("child", p.exitcode, q.get(timeout=5) == float(a["l_per_100km"].sum()))
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_THREADING_LAYER"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "layer omp" not in r.stdout and "child 0 True" in r.stdout, r.stdout + r.stderr[-2000:]


def test_borrowed_views_take_arrays_only():
    from numba import njit
    from numba.core.errors import TypingError

    from benchkit.jit import _borrowed_intrinsic

    @njit
    def f(x):
        return _borrowed_intrinsic(x)

    with pytest.raises((TypeError, TypingError), match="takes an array"):
        f(1.0)
