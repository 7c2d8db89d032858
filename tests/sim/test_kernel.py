"""The compiled kernel against the Python reference loop: the same numbers, and a fallback."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from benchkit.maps import MapLookup, build_maps
from benchkit.reduce.campaign import ReduceSettings, reduce_campaign
from benchkit.sim import compiled
from benchkit.sim.batch import simulate_batch
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate, simulate_python
from benchkit.sim.oil import ThermalOil
from benchkit.sim.presets import paper_car

#: the kernel does the reference loop's arithmetic in the same order; rounding may differ only
#: where numba and CPython evaluate a power or a reduction differently
REL = 1e-9


@pytest.fixture(scope="module")
def maps(paper_campaign, tmp_path_factory):
    res = reduce_campaign(paper_campaign, tmp_path_factory.mktemp("k"), ReduceSettings(workers=1))
    return build_maps(pd.read_parquet(f"{res.out_dir}/points.parquet"), campaign=res.campaign)


@pytest.mark.parametrize("method", ["piecewise", "interpolated"])
@pytest.mark.parametrize("cycle,mode", [("udds", "driver"), ("const120", "cruise"), ("us06", "driver")])
def test_kernel_matches_the_python_loop(maps, method, cycle, mode):
    car = paper_car(MapLookup(maps, method).torque_loss_nm)
    assert compiled.can_compile(car)
    cyc = get_cycle(cycle)
    fast, ref = simulate(car, cyc, mode), simulate_python(car, cyc, mode)
    assert fast.l_per_100km == pytest.approx(ref.l_per_100km, rel=REL)
    for k, v in ref.audit.items():
        assert fast.audit[k] == pytest.approx(v, rel=REL, abs=1e-6), k
    for k, v in ref.phases.items():
        assert fast.phases[k] == pytest.approx(v, rel=REL), k
    assert fast.trace["seconds_outside_tolerance"] == ref.trace["seconds_outside_tolerance"]
    assert fast.trace["rms_deviation_kmh"] == pytest.approx(ref.trace["rms_deviation_kmh"], rel=REL)
    assert list(fast.series.columns) == list(ref.series.columns)
    np.testing.assert_allclose(fast.series.to_numpy(), ref.series.to_numpy(), rtol=REL, atol=1e-9)


def test_a_loss_without_tables_and_the_oil_model_run_in_python(maps):
    look = MapLookup(maps, "piecewise")
    wrapped = paper_car(lambda i, n, t: look.torque_loss_nm(i, n, t))
    assert not compiled.can_compile(wrapped)
    oil = replace(paper_car(look.torque_loss_nm), oil=ThermalOil())
    assert not compiled.can_compile(oil)
    cyc = get_cycle("eudc")
    a, b = simulate(wrapped, cyc), simulate(paper_car(look.torque_loss_nm), cyc)
    assert a.l_per_100km == pytest.approx(b.l_per_100km, rel=REL)  # Python loop == kernel
    # the batch's Python fallback gives the kernel's rows
    fast = simulate_batch(paper_car(look.torque_loss_nm), cyc, mass_kg=np.array([1500.0, 1900.0]))
    slow = simulate_batch(wrapped, cyc, mass_kg=np.array([1500.0, 1900.0]))
    for c in ("l_per_100km", "cvt_loss_j", "brake_energy_j", "seconds_outside_tolerance"):
        np.testing.assert_allclose(fast[c], slow[c], rtol=REL, atol=1e-6)


def test_implementation_python_is_honoured(maps):
    car = paper_car(MapLookup(maps, "piecewise").torque_loss_nm)
    r = simulate(car, get_cycle("eudc"), implementation="python")
    assert r.l_per_100km == pytest.approx(simulate(car, get_cycle("eudc")).l_per_100km, rel=REL)
    with pytest.raises(ValueError, match="implementation must be one of"):
        simulate(car, get_cycle("eudc"), implementation="fortran")
