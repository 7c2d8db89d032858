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
    assert fast.trace["within_tolerance"] == ref.trace["within_tolerance"]
    assert fast.trace["max_abs_deviation_kmh"] == pytest.approx(ref.trace["max_abs_deviation_kmh"], rel=REL)
    assert fast.distance_km == pytest.approx(ref.distance_km, rel=REL)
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


def test_implementation_python_is_honoured(maps, monkeypatch):
    car = paper_car(MapLookup(maps, "piecewise").torque_loss_nm)
    fast = simulate(car, get_cycle("eudc"))

    def no_kernel(*a, **k):
        raise AssertionError("the kernel ran")

    monkeypatch.setattr(compiled, "run_compiled", no_kernel)
    r = simulate(car, get_cycle("eudc"), implementation="python")
    assert r.l_per_100km == pytest.approx(fast.l_per_100km, rel=REL)
    with pytest.raises(AssertionError, match="the kernel ran"):
        simulate(car, get_cycle("eudc"))
    with pytest.raises(ValueError, match="implementation must be one of"):
        simulate(car, get_cycle("eudc"), implementation="fortran")


def test_interior_blends_match_the_python_fallback(maps):
    """Between the bound maps (not only at -1, 0, +1) the kernel blends as the Python path does."""
    look = {b: MapLookup(maps, "piecewise", bound=b).torque_loss_nm for b in ("mean", "lower", "upper")}
    car = paper_car(look["mean"])
    blends = np.array([-0.5, 0.3, 0.8])
    cyc = get_cycle("eudc")
    fast = simulate_batch(car, cyc, loss_blend=blends, lower_loss=look["lower"], upper_loss=look["upper"])
    wrapped = {b: (lambda f: (lambda i, n, t: f(i, n, t)))(f) for b, f in look.items()}  # no tables: Python
    slow = simulate_batch(replace(car, cvt_loss=wrapped["mean"]), cyc, loss_blend=blends,
                          lower_loss=wrapped["lower"], upper_loss=wrapped["upper"])
    np.testing.assert_allclose(fast["l_per_100km"], slow["l_per_100km"], rtol=REL)
    np.testing.assert_allclose(fast["cvt_loss_j"], slow["cvt_loss_j"], rtol=REL)
    assert fast["cvt_loss_j"].is_monotonic_increasing  # more of the upper map, more loss


def test_a_rule_that_only_inherits_a_kernel_code_is_not_compiled(maps):
    from benchkit.maps.lookup import LOOKUP_METHODS, Piecewise

    class Shifted(Piecewise):  # another band rule: must not run as plain piecewise in the kernel
        def scalar(self, speed_rpm):
            return super().scalar(speed_rpm + 300.0)

    LOOKUP_METHODS["shifted-test"] = Shifted
    try:
        look = MapLookup(maps, "shifted-test")
        assert look.loss_tables() is None and not compiled.can_compile(paper_car(look.torque_loss_nm))
    finally:
        del LOOKUP_METHODS["shifted-test"]
    assert MapLookup(maps, "piecewise").loss_tables() is not None
