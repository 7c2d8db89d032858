"""One source for the simulator: the kernel compiled by numba and the same source run as plain
Python give the same numbers; drivelines whose loss is not a map are refused with a clear error."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from benchkit.maps import MapLookup
from benchkit.sim import compiled
from benchkit.sim.cycles import get_cycle
from benchkit.jit import plain
from benchkit.sim.loop import simulate
from benchkit.sim.model import Standstill
from benchkit.sim.oil import ThermalOil
from benchkit.sim.presets import paper_car

#: the same arithmetic in the same order; numba may fuse or reorder a floating-point operation
#: (fast paths of ``**``, min/max), so agreement is to rounding, not bit for bit
REL = 1e-9


def test_the_plain_copy_is_plain_python_and_the_module_is_compiled():
    from numba.core.registry import CPUDispatcher

    from benchkit.sim import kernel, physics

    k_py, ph_py = plain("benchkit.sim.kernel"), plain("benchkit.sim.physics")
    assert isinstance(kernel.run_variant, CPUDispatcher) and isinstance(physics.bilinear, CPUDispatcher)
    assert not isinstance(k_py.run_variant, CPUDispatcher) and not isinstance(ph_py.bilinear, CPUDispatcher)
    assert k_py.bilinear is ph_py.bilinear  # the plain kernel calls the plain physics, not the compiled one
    rules_py = plain("benchkit.maps.rules")
    assert ph_py.map_loss_nm is rules_py.map_loss_nm and not isinstance(rules_py.map_loss_nm, CPUDispatcher)
    assert k_py.run_variant.__code__.co_filename == kernel.run_variant.py_func.__code__.co_filename  # one file


@pytest.mark.parametrize("variant", ["map", "interpolated", "oil_law", "speed_weight", "neutral", "pedal_schedule"])
def test_compiled_and_python_agree(sim_maps, variant):
    method = "interpolated" if variant == "interpolated" else "piecewise"
    car = paper_car(MapLookup(sim_maps, method).torque_loss_nm)
    changes = {"oil_law": {"oil": ThermalOil(initial_c=70.0), "oil_loss_per_k": -0.006},
               "speed_weight": {"loss_interp_weight": 2.0},
               "neutral": {"standstill": Standstill("neutral", 6.0)},
               "pedal_schedule": {"schedule": replace(car.schedule, axis="pedal_pct")}}.get(variant, {})
    car = replace(car, **changes)
    for cyc, mode in (("udc", "driver"), ("const90", "cruise")):
        fast = simulate(car, get_cycle(cyc), mode)
        slow = simulate(car, get_cycle(cyc), mode, implementation="python")
        assert fast.l_per_100km == pytest.approx(slow.l_per_100km, rel=REL)
        for k, v in slow.audit.items():
            assert fast.audit[k] == pytest.approx(v, rel=REL, abs=1e-6), k
        assert fast.trace == pytest.approx(slow.trace, rel=REL)
        np.testing.assert_allclose(fast.series.to_numpy(), slow.series.to_numpy(), rtol=REL, atol=1e-9)


def test_numba_disable_jit_runs_the_same_source(sim_maps, tmp_path):
    """NUMBA_DISABLE_JIT=1 (numba's own switch) gives the compiled figure: nothing else is needed
    to step through the kernel in a debugger."""
    import pickle

    car = paper_car(MapLookup(sim_maps, "piecewise").torque_loss_nm)
    (tmp_path / "car.pkl").write_bytes(pickle.dumps(car))
    code = ("import pickle, sys\nfrom numba.core.registry import CPUDispatcher\n"
            "from benchkit.sim import kernel\nfrom benchkit.sim.cycles import get_cycle\n"
            "from benchkit.sim.loop import simulate\n"
            "assert not isinstance(kernel.run_variant, CPUDispatcher)\n"
            f"car = pickle.loads(open({str(tmp_path / 'car.pkl')!r}, 'rb').read())\n"
            "print(repr(simulate(car, get_cycle('eudc')).l_per_100km))\n")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert float(r.stdout.strip()) == pytest.approx(simulate(car, get_cycle("eudc")).l_per_100km, rel=REL)


def test_an_unknown_implementation_is_refused(sim_maps):
    car = paper_car(MapLookup(sim_maps, "piecewise").torque_loss_nm)
    with pytest.raises(ValueError, match="implementation must be one of compiled, python"):
        simulate(car, get_cycle("eudc"), implementation="fortran")


def test_a_loss_function_is_refused_unless_tabulated(sim_maps):
    look = MapLookup(sim_maps, "piecewise")
    wrapped = paper_car(look.torque_loss_nm)
    wrapped = replace(wrapped, cvt_loss=lambda i, n, t: look.torque_loss_nm(i, n, t))
    assert not compiled.can_compile(wrapped)
    with pytest.raises(ValueError, match="not a map lookup.*tabulate_loss"):
        simulate(wrapped, get_cycle("eudc"))
    # a function sampled onto the paper's test matrix: the table holds the function's values at
    # its grid points, and between them the map's rules (linear in ratio and torque)
    fn = lambda i, n, t: 2.0 + 0.01 * t + 0.5 * i + 0.0004 * n  # noqa: E731 - a loss law, linear in all
    tab = compiled.tabulate_loss(fn)
    assert tab(1.05, 2000.0, 100.0) == pytest.approx(fn(1.05, 2000.0, 100.0), rel=1e-12)
    assert tab(0.85, 2000.0, 130.0) == pytest.approx(fn(0.85, 2000.0, 130.0), rel=1e-12)  # linear between
    assert tab(1.05, 2100.0, 100.0) == pytest.approx(fn(1.05, 2000.0, 100.0), rel=1e-12)  # Eq. 45 band
    r = simulate(replace(wrapped, cvt_loss=tab), get_cycle("eudc"))
    assert np.isfinite(r.l_per_100km) and abs(r.audit_residual) < 0.005


def test_a_rule_that_only_inherits_a_kernel_code_is_not_compiled(sim_maps):
    from benchkit.maps.lookup import LOOKUP_METHODS, Piecewise

    class Shifted(Piecewise):  # another band rule: must not run as plain piecewise in the kernel
        def scalar(self, speed_rpm):
            return super().scalar(speed_rpm + 300.0)

    LOOKUP_METHODS["shifted-test"] = Shifted
    try:
        look = MapLookup(sim_maps, "shifted-test")
        assert look.loss_tables() is None and not compiled.can_compile(paper_car(look.torque_loss_nm))
    finally:
        del LOOKUP_METHODS["shifted-test"]
    assert MapLookup(sim_maps, "piecewise").loss_tables() is not None
