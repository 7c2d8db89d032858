"""A :class:`Driveline` and a cycle packed into the records of ``benchkit.sim.kernel``, and the
call that runs the kernel, compiled or as plain Python (the same source, ``benchkit.jit``).

Every driveline benchkit builds runs here: its CVT loss is a map lookup that hands over its
numbers (``benchkit.maps.MapLookup.loss_tables``, or :func:`tabulate_loss` for a loss written
as a function), and its oil-temperature model and the diagnosis's loss laws are parameters.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from benchkit.maps.rules import kernel_array
from benchkit.sim import physics
from benchkit.sim.cycles import Cycle
from benchkit.sim.driver import get_driver
from benchkit.sim.kernel_inputs import (
    PAR,
    ConverterIn,
    CycleIn,
    DriverIn,
    EngineIn,
    MapIn,
    OilIn,
    ScheduleIn,
    VehicleIn,
)
from benchkit.sim.model import CvtLoss, Driveline

if TYPE_CHECKING:
    from benchkit.maps.lookup import LossTables

__all__ = [
    "PAR",
    "IMPLEMENTATIONS",
    "base_parameters",
    "can_compile",
    "cycle_inputs",
    "loss_tables_of",
    "model_inputs",
    "run_compiled",
    "stacked_tables",
    "tabulate_loss",
    "warm_up",
]

#: how the kernel runs: compiled by numba, or the same source as plain Python
IMPLEMENTATIONS = ("compiled", "python")


def loss_tables_of(loss: CvtLoss | None) -> LossTables | None:
    """The :class:`~benchkit.maps.lookup.LossTables` behind ``loss``, or None."""
    from benchkit.maps.lookup import lookup_behind

    get = getattr(lookup_behind(loss), "loss_tables", None)
    return None if get is None else get()


class TabulatedLoss:
    """A CVT loss given as a function, sampled onto a piecewise map grid (one band per speed).

    For losses written as Python functions (a test's analytic loss, a user's model): the kernel
    runs map tables only. ``torque_loss_nm`` evaluates the tables by the map's rules.
    """

    def __init__(self, fn: CvtLoss, ratios, speeds_rpm, torques_nm):
        from benchkit.maps.lookup import LossTables

        rl, sp, tq = (np.asarray(a, dtype=float) for a in (ratios, speeds_rpm, torques_nm))
        z = np.array([[[float(fn(r, s, t)) for t in tq] for r in rl] for s in sp])
        slope = (z[:, :, -1] - z[:, :, -2]) / (tq[-1] - tq[-2])
        k_lo = z[:, :, 0] / tq[0]
        edges = (sp[1:] + sp[:-1]) / 2.0
        self._tables = LossTables(0, sp, edges, rl, tq, z, slope, k_lo)

    def loss_tables(self):
        return self._tables

    def torque_loss_nm(self, ratio, input_speed_rpm, input_torque_nm):
        from benchkit.jit import python
        from benchkit.sim.physics import map_loss_nm

        map_loss_nm = python(map_loss_nm)

        t = self._tables
        L, s, k = t.loss_nm[None], t.slope_hi[None], t.k_lo[None]
        f = np.vectorize(
            lambda a, b, c: map_loss_nm(
                0, t.speeds_rpm, t.edges_rpm, t.ratios, t.torques_nm, L, s, k, 0.0, float(a), float(b), float(c)
            )
        )
        out = f(ratio, input_speed_rpm, input_torque_nm)
        return float(out) if np.ndim(out) == 0 else out


#: the default torque grid of :func:`tabulate_loss` [N·m]: the paper's test matrix
_TABULATE_TORQUES_NM = tuple(float(t) for t in range(20, 201, 20))


def tabulate_loss(
    fn: CvtLoss,
    ratios=(0.378, 0.7, 1.05, 1.5, 2.631),
    speeds_rpm=(1000.0, 1500.0, 2000.0, 2500.0, 3000.0),
    torques_nm=_TABULATE_TORQUES_NM,
) -> CvtLoss:
    """``fn(ratio, speed_rpm, torque_nm)`` as a map lookup the kernel can run (default grid: the
    paper's test matrix); returns the lookup's ``torque_loss_nm``."""
    return TabulatedLoss(fn, ratios, speeds_rpm, torques_nm).torque_loss_nm


def stacked_tables(mean: CvtLoss, lower: CvtLoss | None = None, upper: CvtLoss | None = None):
    """The kernel's map tables (rule, speeds, edges, ratios, torques, loss, slope, k) with the
    mean, lower and upper maps stacked on a first axis; None where they cannot be compiled or
    do not share one grid and rule. Missing bounds repeat the mean map."""
    found = [loss_tables_of(f) if f is not None else None for f in (mean, lower, upper)]
    first = found[0]
    if first is None or (lower is not None and found[1] is None) or (upper is not None and found[2] is None):
        return None
    tabs = [t if t is not None else first for t in found]
    m = tabs[0]
    for t in tabs[1:]:
        same = (
            t.speed_rule == m.speed_rule
            and t.loss_nm.shape == m.loss_nm.shape
            and all(np.array_equal(getattr(t, a), getattr(m, a)) for a in ("speeds_rpm", "ratios", "torques_nm"))
        )
        if not same:
            return None
    c = kernel_array
    return (
        int(m.speed_rule),
        c(m.speeds_rpm, dtype=float),
        c(m.edges_rpm, dtype=float),
        c(m.ratios, dtype=float),
        c(m.torques_nm, dtype=float),
        c(np.stack([t.loss_nm for t in tabs]), dtype=float),
        c(np.stack([t.slope_hi for t in tabs]), dtype=float),
        c(np.stack([t.k_lo for t in tabs]), dtype=float),
    )


def can_compile(model: Driveline) -> bool:
    """Whether ``model``'s CVT loss hands the kernel its tables (every driveline benchkit builds does)."""
    return loss_tables_of(model.cvt_loss) is not None


def _require_tables(model: Driveline):
    maps = stacked_tables(model.cvt_loss)
    if maps is None:
        raise ValueError(
            f"driveline {model.name!r}: its CVT loss is not a map lookup; give a "
            "benchkit.maps.MapLookup's torque_loss_nm, or wrap a loss function with "
            "benchkit.sim.compiled.tabulate_loss"
        )
    return maps


def cycle_inputs(cycle: Cycle, mode: str, dt_s: float) -> CycleIn:
    """The cycle on the kernel's time grid (speeds [m/s], acceleration [m/s²], band [km/h])."""
    from benchkit.sim.loop import reference_arrays, tolerance_band

    _, v_ref, v_ahead, a_ref, grade = reference_arrays(cycle, get_driver(mode).look_ahead_s, dt_s)
    lo, hi = tolerance_band(v_ref * 3.6, dt_s)
    c = kernel_array
    return CycleIn(float(dt_s), c(v_ref), c(v_ahead), c(a_ref), c(grade), c(lo), c(hi))


def model_inputs(m: Driveline, mode: str) -> tuple:
    """(vehicle, driver, engine, converter, schedule, oil) records of the kernel."""
    p = get_driver(mode)
    e, tc, s = m.engine, m.torque_converter, m.schedule
    a = np.asarray(e.accessory, dtype=float)
    f = kernel_array
    st = m.standstill
    veh = VehicleIn(
        float(m.wheel_radius_m),
        float(m.j_cvt_output_kgm2),
        float(m.n_wheels),
        float(m.j_wheel_kgm2),
        float(m.j_engine_kgm2),
        float(m.j_cvt_input_kgm2),
        float(m.tcc_lock_kmh),
        float(m.tcc_unlock_kmh),
        float(m.ratio_rate_per_s),
        float(m.ratio_time_constant_s),
        float(m.throttle_filter_s),
        float(m.peak_power_w()),
        float(m.peak_torque_nm()),
        float(m.fuel_density_kg_per_l),
        1.0 if st.mode == "neutral" else 0.0,
        float(st.drag_torque_nm),
    )
    drv = DriverIn(float(p.kp_per_s), float(p.ki_per_s2), float(p.integral_limit_mps_s), float(p.force_rate_n_per_s))
    t_n, t_a, t_z = e.throttle_table()
    eng = EngineIn(
        f(t_n),
        f(t_a),
        f(t_z),
        f(a[:, 0]),
        f(a[:, 1]),
        f(e.fuel_speeds_rpm, dtype=float),
        f(e.fuel_torques_nm, dtype=float),
        f(e.fuel_g_per_s, dtype=float),
        float(e.fuel_cutoff_rpm),
        float(e.idle_speed_rpm),
        float(e.max_speed_rpm),
    )
    tcv = ConverterIn(f(tc.speed_ratio, dtype=float), f(tc.pump_coeff, dtype=float), f(tc.torque_ratio, dtype=float))
    sch = ScheduleIn(
        f(s.vehicle_speeds_kmh, dtype=float),
        f(s.throttles_pct, dtype=float),
        f(s.input_speed_rpm, dtype=float),
        s.axis == "pedal_pct",
    )
    o = m.oil
    if o is None:
        oil = OilIn(0.0, math.nan, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 80.0, 0.0, 0.0)
    else:
        oil = OilIn(
            1.0,
            float(o.initial_c),
            float(o.heat_capacity_j_per_k),
            float(o.warmer_w_per_k),
            float(o.coolant_c),
            float(o.cooler_w_per_k),
            float(o.cooler_open_w_per_k),
            float(o.thermostat_c),
            float(o.ambient_c),
            float(m.oil_loss_per_k),
            float(m.oil_loss_ref_c),
            physics.OIL_LAWS[m.oil_loss_law],
            float(o.cooler_w_per_k_per_kmh),
        )
    return veh, drv, eng, tcv, sch, oil


def map_input(maps: tuple, interp_weight: float = 0.0) -> MapIn:
    """The kernel's CVT loss map record from :func:`stacked_tables` and the driveline's loss law.

    Parameters
    ----------
    maps : tuple
        The stacked map tables (rule, speeds [r/min], band edges [r/min], ratios [-], torques
        [N·m], loss [N·m], slope, k) of :func:`stacked_tables`.
    interp_weight : float, optional
        Weight w of the interpolated lookup in L_rule + w (L_interpolated - L_rule) [-]; 0: the
        map's own speed rule (Eq. 45).

    Returns
    -------
    MapIn
        The record ``benchkit.sim.kernel`` reads.

    References
    ----------
    The paper's Eq. 45 (the speed bands of the piecewise lookup).
    """
    values = (*maps, float(interp_weight))
    return MapIn(*values)


def base_parameters(m: Driveline, nv: int = 1) -> np.ndarray:
    """The (nv, len(PAR)) parameter matrix of ``nv`` copies of the driveline ``m``."""
    row = [
        m.mass_kg,
        m.final_drive_ratio,
        m.ratio_min,
        m.ratio_max,
        0.0,
        1.0,
        m.road.f0_n,
        m.road.f1_n_per_kmh,
        m.road.f2_n_per_kmh2,
    ]
    return np.tile(np.asarray(row, dtype=float), (nv, 1))


def _prefer_fork_safe_threads() -> None:
    """Ask numba for a fork-safe threading layer, if nothing has chosen one yet.

    benchkit's processes backend forks its workers (Linux, Python 3.11), and numba's default
    pick there, GNU OpenMP, is not fork-safe: a fork after its threads have started kills the
    child. Only where the layer is numba's default (no ``NUMBA_THREADING_LAYER``) and numba has
    not started its threads; it then picks TBB if installed, else its own ``workqueue``, which
    must not be entered from two Python threads at once (numba aborts the process if it is).
    """
    import numba
    from numba.np.ufunc import parallel

    started = getattr(parallel, "_is_initialized", True)  # numba's private flag; if it goes, leave the layer alone
    # numba.config sets its options at import time, from the environment: invisible to mypy
    if numba.config.THREADING_LAYER == "default" and not started:  # type: ignore[attr-defined]
        numba.config.THREADING_LAYER = "forksafe"  # type: ignore[attr-defined]


def _kernel(implementation: str):
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {', '.join(IMPLEMENTATIONS)}, not {implementation!r}")
    if implementation == "python":
        from benchkit.jit import plain

        return plain("benchkit.sim.kernel")
    from benchkit.sim import kernel

    return kernel


def run_compiled(
    m: Driveline,
    cycle: Cycle,
    mode: str,
    dt_s: float,
    par: np.ndarray | None = None,
    maps: tuple | None = None,
    record: bool = False,
    threads: int = 1,
    implementation: str = "compiled",
):
    """Run the kernel; returns ``(out, series, n_steps)`` (see ``kernel.run_variants``).

    ``par`` defaults to the driveline itself (one variant), ``maps`` to its loss map.
    ``threads`` > 1 spreads the variants over that many of numba's threads (at most numba's
    thread count; no series then): the same numbers, bit for bit, in less wall time.
    """
    k = _kernel(implementation)
    maps = _require_tables(m) if maps is None else maps
    par = base_parameters(m) if par is None else par
    cyc = cycle_inputs(cycle, mode, dt_s)
    veh, drv, eng, tcv, sch, oil = model_inputs(m, mode)
    mp = map_input(maps, m.loss_interp_weight)
    par = kernel_array(par)
    if threads > 1 and not record and par.shape[0] > 1 and implementation == "compiled":
        import numba

        _prefer_fork_safe_threads()
        before = numba.get_num_threads()
        # numba.config sets its options at import time, from the environment: invisible to mypy
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        try:
            out = k.run_variants_threaded(par, veh, drv, cyc, eng, tcv, sch, mp, oil)
        finally:
            numba.set_num_threads(before)
        return out, np.zeros((0, 0)), cyc.v_ref_mps.shape[0]
    out, rec = k.run_variants(par, veh, drv, cyc, eng, tcv, sch, mp, oil, record)
    return out, rec, cyc.v_ref_mps.shape[0]


def warm_up(threads: bool = False) -> None:
    """Compile the simulator's entries, or load them from the cache (``benchkit.jit``), with tiny
    runs: the time loop and the lookups' array loops a forecast calls
    (``benchkit.jit_cache.FORECAST_ENTRIES``), and with ``threads`` the threaded loop.

    ``make install`` runs it (``python -m benchkit.sim.compiled``), so that the first forecast
    loads the simulator instead of compiling it; call it before forking workers so that they
    inherit the compiled code. The inputs' arrays are of the kind the callers pass (C-contiguous,
    writable float arrays: ``rules.kernel_array``), so the compiled signatures are the ones they use.
    """
    from benchkit.maps import rules
    from benchkit.sim import kernel

    speeds, one = np.array([1000.0, 2000.0]), np.array([1200.0])
    rules.speed_weights_many(0, speeds, np.array([1500.0]), one)
    L = np.ones((1, 2, 2, 2))
    zero = np.zeros(1, dtype=np.int64)
    rules.loss_at_weights_many(L, L[:, :, :, 0], L[:, :, :, 0], speeds, speeds, zero, zero, one * 0, one, one)
    physics.bilinear_many(speeds, speeds, np.ones((2, 2)), one, one)
    from benchkit.sim.warm_up_inputs import warm_up_inputs

    args = warm_up_inputs()
    kernel.run_variants(*args, True)
    if threads:
        par = args[0]
        kernel.run_variants_threaded(np.vstack([par, par]), *args[1:])


if __name__ == "__main__":  # python -m benchkit.sim.compiled [--threads]: what make compile runs
    import sys
    import time

    from benchkit.jit_cache import cache_dir

    t0 = time.perf_counter()
    warm_up(threads="--threads" in sys.argv[1:])
    print(f"benchkit: the simulator is compiled ({time.perf_counter() - t0:.1f} s; in {cache_dir()})", file=sys.stderr)
