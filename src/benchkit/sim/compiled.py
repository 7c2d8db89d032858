"""The compiled fast path: a :class:`Driveline` and a cycle packed for ``benchkit.sim.kernel``.

It applies when the CVT loss is a map lookup that can hand over its numbers (the owner of the
``cvt_loss`` method offers ``loss_tables()``, as ``benchkit.maps.MapLookup`` does, with a speed
rule the kernel knows) and no oil-temperature model is attached. Anything else (a loss written
as a Python function, the diagnosis's oil extension) runs the Python loop.
"""

from __future__ import annotations

import numpy as np

from benchkit.sim.cycles import Cycle
from benchkit.sim.driver import get_driver
from benchkit.sim.model import CvtLoss, Driveline

#: columns of the per-variant parameter matrix the kernel takes
PAR = ("mass_kg", "final_drive_ratio", "ratio_min", "ratio_max", "loss_blend", "schedule_speed_scale", "f0_n",
       "f1_n_per_kmh", "f2_n_per_kmh2")


def loss_tables_of(loss: CvtLoss | None):
    """The :class:`~benchkit.maps.lookup.LossTables` behind ``loss``, or None."""
    owner = getattr(loss, "__self__", None)
    get = getattr(owner, "loss_tables", None)
    if get is None or getattr(loss, "__name__", "") != "torque_loss_nm":
        return None
    return get()


def stacked_tables(mean: CvtLoss, lower: CvtLoss | None = None, upper: CvtLoss | None = None):
    """The kernel's map tuple (rule, speeds, edges, ratios, torques, loss, slope, k) with the
    mean, lower and upper maps stacked on a first axis; None where they cannot be compiled or
    do not share one grid and rule. Missing bounds repeat the mean map."""
    tabs = [loss_tables_of(f) if f is not None else None for f in (mean, lower, upper)]
    if tabs[0] is None or (lower is not None and tabs[1] is None) or (upper is not None and tabs[2] is None):
        return None
    tabs = [t if t is not None else tabs[0] for t in tabs]
    m = tabs[0]
    for t in tabs[1:]:
        same = (t.speed_rule == m.speed_rule and t.loss_nm.shape == m.loss_nm.shape
                and all(np.array_equal(getattr(t, a), getattr(m, a)) for a in ("speeds_rpm", "ratios", "torques_nm")))
        if not same:
            return None
    return (m.speed_rule, m.speeds_rpm, m.edges_rpm, m.ratios, m.torques_nm,
            np.ascontiguousarray(np.stack([t.loss_nm for t in tabs])),
            np.ascontiguousarray(np.stack([t.slope_hi for t in tabs])),
            np.ascontiguousarray(np.stack([t.k_lo for t in tabs])))


def can_compile(model: Driveline) -> bool:
    return model.oil is None and model.cvt_loss_oil is None and loss_tables_of(model.cvt_loss) is not None


def cycle_inputs(cycle: Cycle, mode: str, dt_s: float) -> tuple:
    """The cycle as the kernel's tuple: dt, v_ref, v_ahead, a_ref [m/s, m/s²], grade, band lo, hi [km/h]."""
    from benchkit.sim.loop import reference_arrays, tolerance_band

    _, v_ref, v_ahead, a_ref, grade = reference_arrays(cycle, get_driver(mode).look_ahead_s, dt_s)
    lo, hi = tolerance_band(v_ref * 3.6, dt_s)
    return (float(dt_s), v_ref, v_ahead, a_ref, grade, np.ascontiguousarray(lo), np.ascontiguousarray(hi))


def model_inputs(m: Driveline, mode: str) -> tuple:
    """(vehicle, driver, engine, torque converter, schedule) tuples of the kernel."""
    p = get_driver(mode)
    e, tc, s = m.engine, m.torque_converter, m.schedule
    a = np.asarray(e.accessory, dtype=float)
    f = np.ascontiguousarray
    veh = (m.wheel_radius_m, m.j_cvt_output_kgm2, float(m.n_wheels), m.j_wheel_kgm2, m.j_engine_kgm2,
           m.j_cvt_input_kgm2, m.tcc_lock_kmh, m.tcc_unlock_kmh, m.ratio_rate_per_s, m.peak_power_w(),
           m.peak_torque_nm(), m.fuel_density_kg_per_l)
    drv = (p.kp_per_s, p.ki_per_s2, p.integral_limit_mps_s, float(p.force_rate_n_per_s))
    eng = (f(e.speeds_rpm, dtype=float), f(e.max_torque_nm, dtype=float), f(e.motoring_torque_nm, dtype=float),
           f(a[:, 0]), f(a[:, 1]), f(e.fuel_speeds_rpm, dtype=float), f(e.fuel_torques_nm, dtype=float),
           f(e.fuel_g_per_s, dtype=float), float(e.fuel_cutoff_rpm), float(e.idle_speed_rpm), float(e.max_speed_rpm))
    tcv = (f(tc.speed_ratio, dtype=float), f(tc.pump_coeff, dtype=float), f(tc.torque_ratio, dtype=float))
    sch = (f(s.vehicle_speeds_kmh, dtype=float), f(s.throttles_pct, dtype=float), f(s.input_speed_rpm, dtype=float))
    return tuple(float(x) for x in veh), tuple(float(x) for x in drv), eng, tcv, sch


def base_parameters(m: Driveline, nv: int = 1) -> np.ndarray:
    """The (nv, len(PAR)) parameter matrix of ``nv`` copies of the driveline ``m``."""
    row = [m.mass_kg, m.final_drive_ratio, m.ratio_min, m.ratio_max, 0.0, 1.0, m.road.f0_n, m.road.f1_n_per_kmh,
           m.road.f2_n_per_kmh2]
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
    if numba.config.THREADING_LAYER == "default" and not started:
        numba.config.THREADING_LAYER = "forksafe"


def run_compiled(m: Driveline, cycle: Cycle, mode: str, dt_s: float, par: np.ndarray, maps: tuple,
                 record: bool = False, threads: int = 1):
    """Run the kernel; returns ``(out, series, n_steps)`` (see ``kernel.run_variants``).

    ``threads`` > 1 spreads the variants over that many of numba's threads (at most numba's
    thread count; no series then): the same numbers, bit for bit, in less wall time.
    """
    from benchkit.sim.kernel import run_variants, run_variants_threaded

    cyc = cycle_inputs(cycle, mode, dt_s)
    veh, drv, eng, tcv, sch = model_inputs(m, mode)
    par = np.ascontiguousarray(par, dtype=float)
    if threads > 1 and not record and par.shape[0] > 1:
        import numba

        _prefer_fork_safe_threads()
        before = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            out = run_variants_threaded(par, veh, drv, cyc, eng, tcv, sch, maps)
        finally:
            numba.set_num_threads(before)
        return out, np.zeros((0, 0)), cyc[1].shape[0]
    out, rec = run_variants(par, veh, drv, cyc, eng, tcv, sch, maps, record)
    return out, rec, cyc[1].shape[0]
