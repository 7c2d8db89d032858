"""The forward time loop: driver -> throttle -> ratio schedule -> TC -> CVT -> vehicle.

Forward (driver in the loop): the car accelerates from the torque its engine makes through the
torque converter and the CVT, not from the trace. Each step of ``dt_s``:

1. the driver turns the speed error into a demanded wheel force (``benchkit.sim.driver``);
2. the pedal (demanded force over the force available at full load) and the vehicle speed give
   the target CVT input speed (Eq. 46), hence the target ratio (Eq. 4, 16), approached at the
   ratio-rate limit;
3. the throttle controller inverts the driveline for the demanded force (Eq. 1, 35, map loss)
   and clips the throttle to 0..100 %; closed throttle above the cut-off speed cuts fuel;
   the brake takes what the closed throttle cannot;
4. locked TCC (Eq. 13-14, 35): engine and CVT input turn together; unlocked (Eq. 8-12): the
   engine speed is a state, integrated semi-implicitly against the pump torque;
5. the vehicle (Eq. 23-24, 35) integrates; fuel (Eq. 5-7) integrates.

Power terms of the energy audit use the mid-step speeds, so that the work of the forces equals
the change of kinetic energy of the discrete update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from benchkit.sim.cycles import Cycle
from benchkit.sim.driver import Driver, get_driver
from benchkit.sim.engine import GASOLINE_LHV_J_PER_G, RPM_TO_RADS
from benchkit.sim.model import Driveline
from benchkit.sim.schedule import ratio_for_speed

SERIES = ("time_s", "target_speed_kmh", "vehicle_speed_kmh", "pedal_pct", "throttle_pct", "ratio", "tcc_locked",
          "engine_speed_rpm", "engine_torque_nm", "cvt_input_speed_rpm", "cvt_input_torque_nm", "cvt_loss_nm",
          "cvt_efficiency", "brake_force_n", "fuel_rate_lph", "fuel_cumulative_l", "oil_temp_c")
#: largest stable time step [s] (at 1 s the idle controller overshoots; seen on UDDS at 518 s)
MAX_DT_S = 0.1
AUDIT = ("fuel_energy_j", "engine_work_j", "accessory_loss_j", "tc_loss_j", "cvt_loss_j", "brake_energy_j",
         "road_load_work_j", "kinetic_energy_change_j")


@dataclass
class SimResult:
    """One forecast: figures, the energy audit, the trace deviation and the time series."""

    condition: str
    mode: str
    fuel_l: float
    distance_km: float
    l_per_100km: float
    phases: dict[str, float]
    trace: dict[str, float]
    audit: dict[str, float]
    series: pd.DataFrame = field(repr=False)

    @property
    def audit_residual(self) -> float:
        """Engine work minus where it went, as a share of the positive engine work [-]."""
        return audit_residual(self.audit)

    def summary(self) -> dict:
        return {"condition": self.condition, "mode": self.mode, "l_per_100km": self.l_per_100km,
                "fuel_l": self.fuel_l, "distance_km": self.distance_km, "phases_l_per_100km": self.phases,
                "trace": self.trace, "energy_audit_j": self.audit, "audit_residual": self.audit_residual}


def audit_residual(a: dict) -> float:
    """Engine work minus where it went (``AUDIT[2:]``), as a share of the positive engine work [-]."""
    out = sum(a[k] for k in AUDIT[2:])
    return (a["engine_work_j"] - out) / max(a["engine_work_positive_j"], 1.0)


def reference_arrays(cycle: Cycle, look_ahead_s: float, dt_s: float):
    """The cycle on the time grid: time [s], target speed now and ``look_ahead_s`` ahead [m/s],
    target acceleration [m/s²] and grade [-], one value per step."""
    n = int(round(cycle.duration_s / dt_s)) + 1
    t_axis = np.arange(n) * dt_s
    v_ref = np.interp(t_axis, cycle.time_s, cycle.speed_kmh) / 3.6
    v_ahead = np.interp(t_axis + look_ahead_s, cycle.time_s, cycle.speed_kmh) / 3.6
    return t_axis, v_ref, v_ahead, np.gradient(v_ref, dt_s), np.interp(t_axis, cycle.time_s, cycle.grade)


def tolerance_band(v_ref_kmh: np.ndarray, dt: float, tol_kmh: float = 2.0, tol_s: float = 1.0):
    """NEDC-style band (lo, hi) [km/h]: within ``tol_kmh`` of the trace at some time within ``tol_s``."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    k = max(1, int(round(tol_s / dt)))
    v = np.asarray(v_ref_kmh, dtype=float)  # edge-padded running min / max over 2k + 1 samples
    return (minimum_filter1d(v, 2 * k + 1, mode="nearest") - tol_kmh,
            maximum_filter1d(v, 2 * k + 1, mode="nearest") + tol_kmh)


def trace_deviation(t: np.ndarray, v: np.ndarray, v_ref: np.ndarray, tol_kmh: float = 2.0, tol_s: float = 1.0) -> dict:
    """NEDC-style tolerance: speed within ``tol_kmh`` of the trace at some time within ``tol_s``."""
    lo, hi = tolerance_band(v_ref, float(t[1] - t[0]), tol_kmh, tol_s)
    dt = float(t[1] - t[0])
    outside = (v < lo) | (v > hi)
    return {"max_abs_deviation_kmh": float(np.max(np.abs(v - v_ref))),
            "rms_deviation_kmh": float(np.sqrt(np.mean((v - v_ref) ** 2))),
            "seconds_outside_tolerance": float(outside.sum() * dt), "within_tolerance": bool(not outside.any())}


#: how :func:`simulate` may run: the compiled kernel where it applies (``auto``), or always Python
IMPLEMENTATIONS = ("auto", "python")


def simulate(model: Driveline, cycle: Cycle, mode: str = "driver", dt_s: float = 0.1, *,
             implementation: str = "auto") -> SimResult:
    """Run ``cycle`` with ``model``; see the module docstring for the model.

    ``dt_s`` must not exceed :data:`MAX_DT_S`: the idle-speed controller (0.3 s) and the
    converter's engine-speed dynamics are integrated per step and go unstable at coarser steps.
    With ``implementation="auto"`` the compiled kernel (``benchkit.sim.kernel``, the same
    equations, tested to agree to 1e-9) runs wherever it applies (``compiled.can_compile``),
    else :func:`simulate_python`; ``"python"`` always runs the Python loop.
    """
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {', '.join(IMPLEMENTATIONS)}, not {implementation!r}")
    if not 0.0 < dt_s <= MAX_DT_S:
        raise ValueError(f"time step dt_s = {dt_s:g} s: benchkit's forward model needs 0 < dt_s <= {MAX_DT_S:g} s")
    from benchkit.sim import compiled

    if implementation == "auto" and compiled.can_compile(model):
        out, rec, _ = compiled.run_compiled(model, cycle, mode, dt_s, compiled.base_parameters(model),
                                            compiled.stacked_tables(model.cvt_loss), record=True)
        series = pd.DataFrame(rec, columns=list(SERIES))
        return _result(model, cycle, mode, series, audit_from_kernel(out[0]), trace_from_kernel(out[0], dt_s, len(rec)))
    return simulate_python(model, cycle, mode, dt_s)


def audit_from_kernel(o: np.ndarray) -> dict:
    """The energy audit [J] from one row of the kernel's output."""
    from benchkit.sim.kernel import OUT

    a = dict(zip(OUT, (float(x) for x in o)))
    audit = {"fuel_energy_j": a["fuel_g"] * GASOLINE_LHV_J_PER_G}
    audit.update({k: a[k] for k in AUDIT[1:]})
    audit["engine_work_positive_j"] = a["engine_work_positive_j"]
    return audit


def trace_from_kernel(o: np.ndarray, dt_s: float, n_steps: int) -> dict:
    """The trace deviation (as :func:`trace_deviation`) from one row of the kernel's output."""
    from benchkit.sim.kernel import OUT

    a = dict(zip(OUT, (float(x) for x in o)))
    return {"max_abs_deviation_kmh": a["max_abs_deviation_kmh"],
            "rms_deviation_kmh": math.sqrt(a["sum_sq_deviation_kmh2"] / n_steps),
            "seconds_outside_tolerance": a["steps_outside_tolerance"] * dt_s,
            "within_tolerance": a["steps_outside_tolerance"] == 0}


def _result(m: Driveline, cycle: Cycle, mode: str, series: pd.DataFrame, audit: dict,
            trace: dict | None = None) -> SimResult:
    t = series["time_s"].to_numpy()
    v = series["vehicle_speed_kmh"].to_numpy()
    cum = series["fuel_cumulative_l"].to_numpy()
    fuel_l = float(cum[-1])
    dist_km = float(np.trapezoid(v, t) / 3600.0)
    phases = {}
    for name, (t0, t1) in cycle.phases.items():
        sel = (t >= t0) & (t <= t1)
        d = float(np.trapezoid(v[sel], t[sel]) / 3600.0)
        c = cum[sel]
        f = float(c[-1] - c[0]) if len(c) else 0.0
        phases[name] = 100.0 * f / d if d > 0 else math.nan
    if trace is None:
        trace = trace_deviation(t, v, series["target_speed_kmh"].to_numpy())
    return SimResult(condition=cycle.name, mode=mode, fuel_l=fuel_l, distance_km=dist_km,
                     l_per_100km=100.0 * fuel_l / dist_km if dist_km > 0 else math.nan, phases=phases,
                     trace=trace, audit=audit, series=series)


def simulate_python(model: Driveline, cycle: Cycle, mode: str = "driver", dt_s: float = 0.1) -> SimResult:
    """The forward loop in plain Python: the reference implementation, and the one that runs any
    loss function and the oil-temperature model (see :func:`simulate`)."""
    if not 0.0 < dt_s <= MAX_DT_S:
        raise ValueError(f"time step dt_s = {dt_s:g} s: benchkit's forward model needs 0 < dt_s <= {MAX_DT_S:g} s")
    m = model
    if m.cvt_loss_oil is not None and m.oil is None:
        raise ValueError("cvt_loss_oil needs an oil-temperature model (Driveline.oil)")
    eng, tc = m.engine, m.torque_converter
    oil_c = m.oil.initial_c if m.oil is not None else math.nan
    drv = Driver(get_driver(mode))
    t_axis, v_ref_all, v_ahead_all, a_ref_all, grade_all = reference_arrays(cycle, drv.params.look_ahead_s, dt_s)
    n = len(t_axis)
    r, i0, mass = m.wheel_radius_m, m.final_drive_ratio, m.mass_kg
    m_out = m.mass_kg + m.m_rot_out_kg
    jb, jp = m.j_engine_kgm2, m.j_cvt_input_kgm2
    idle_w = eng.idle_speed_rpm * RPM_TO_RADS
    rec = {k: np.zeros(n) for k in SERIES}
    acc = dict.fromkeys(AUDIT, 0.0)
    acc["engine_work_positive_j"] = 0.0
    fuel_g = 0.0

    v = float(v_ref_all[0])
    ratio = ratio_for_speed(m.schedule.target_input_speed(v * 3.6, 0.0), v * 3.6, r, i0, m.ratio_min, m.ratio_max)
    locked = v * 3.6 >= m.tcc_lock_kmh
    w_e = max(v * ratio * i0 / r, idle_w) if locked else idle_w

    def kinetic(v_, w_e_, w_p_):
        return 0.5 * m_out * v_ * v_ + 0.5 * jb * w_e_ * w_e_ + 0.5 * jp * w_p_ * w_p_

    ke0 = kinetic(v, w_e, v * ratio * i0 / r)
    for k in range(n):
        v_kmh = v * 3.6
        grade = grade_all[k]
        if m.cvt_loss_oil is not None:
            def cvt_loss(ratio_, n_, t_, _oil=oil_c):
                return m.cvt_loss_oil(ratio_, n_, t_, _oil)
        else:
            cvt_loss = m.cvt_loss
        # --- TCC lock / unlock (Eq. 13-14; locked at 20, unlocked at 15 km/h)
        if locked and v_kmh < m.tcc_unlock_kmh:
            locked = False
        elif not locked and v_kmh >= m.tcc_lock_kmh:
            w_p = v * ratio * i0 / r
            acc["tc_loss_j"] += 0.5 * jb * (w_e * w_e - w_p * w_p)  # clutch slip energy of the lock-up
            w_e, locked = w_p, True
        j_side = (jb + jp) if locked else jp
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        # --- driver (feed-forward + PI), pedal
        f_road_ref = m.road.force(v_ref_all[k], grade, mass)
        f_dem = drv.force(v, v_ref_all[k], v_ahead_all[k], a_ref_all[k], m_eff * a_ref_all[k] + f_road_ref, m_eff, dt_s)
        f_avail = m.force_available_n(v)
        pedal = min(100.0, max(0.0, 100.0 * f_dem / f_avail))
        # --- ratio schedule (Eq. 46, 4, 16) with rate limit
        target = ratio_for_speed(m.schedule.target_input_speed(v_kmh, pedal), v_kmh, r, i0, m.ratio_min, m.ratio_max)
        step = m.ratio_rate_per_s * dt_s
        new_ratio = ratio + max(-step, min(step, target - ratio))
        didt = (new_ratio - ratio) / dt_s
        ratio = new_ratio
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        f_road = m.road.force(v, grade, mass)
        a_want = (f_dem - f_road) / m_eff
        f_ratio = j_side * ratio * i0 * i0 * v * didt / (r * r)  # Eq. 35, di/dt term
        gear = ratio * i0 / r  # wheel force per N·m at the CVT input
        if locked:
            w_p = v * ratio * i0 / r
            n_e = w_p / RPM_TO_RADS
            w_dot = (a_want * ratio + v * didt) * i0 / r
            t_shaft = (f_dem + f_ratio) / gear  # torque the CVT output must see, referred to its input
            # the throttle request takes the loss at the torque the output needs; the small error
            # (the loss of the loss) is left to the driver's PI
            loss = cvt_loss(ratio, n_e, t_shaft)
            t_acc = eng.accessory_torque(n_e)
            throttle = eng.throttle_for(t_shaft + loss + t_acc, n_e) if n_e <= eng.max_speed_rpm else 0.0
            t_e = eng.torque(throttle, n_e)
            t_cvt_in = t_e - t_acc - (jb + jp) * w_dot
            loss = cvt_loss(ratio, n_e, t_cvt_in)
            f_drive = (t_e - t_acc - loss) * gear - f_ratio
            t_pump = t_turb = 0.0
        else:
            w_p = v * ratio * i0 / r
            n_e, n_t = w_e / RPM_TO_RADS, w_p / RPM_TO_RADS
            t_pump, t_turb, dtb = tc.torques(n_e, n_t)
            t_acc = eng.accessory_torque(n_e)
            t_turb_req = (f_dem + f_ratio) / gear
            loss = cvt_loss(ratio, n_t, t_turb_req)
            t_turb_req += loss
            tr = t_turb / t_pump if t_pump > 1e-9 else 2.0
            t_e_req = max(t_turb_req / tr, 0.0) + t_acc
            t_idle = t_pump + t_acc + jb * (idle_w - w_e) / 0.3  # idle-speed control
            throttle = max(eng.throttle_for(t_e_req, n_e) if pedal > 0 else 0.0, eng.throttle_for(t_idle, n_e))
            t_e = eng.torque(throttle, n_e)
            loss = cvt_loss(ratio, n_t, t_turb)
            f_drive = (t_turb - loss) * gear - f_ratio
            w_dot = 0.0
        f_net = f_drive - f_road
        # the driver brakes (foot off the accelerator) when the car would go faster than wanted:
        # on overrun beyond what the closed throttle gives, or against creep at low speed
        f_brake = max(0.0, f_net - m_eff * a_want) if pedal <= 0.0 else 0.0
        a = (f_net - f_brake) / m_eff
        v_new = v + a * dt_s
        if v_new < 0.0:  # the brake holds the car; it cannot push it backwards
            v_new = 0.0
            a = -v / dt_s
            f_brake = max(0.0, f_net - m_eff * a)
        # --- engine speed state
        w_p_new = v_new * ratio * i0 / r
        if locked:
            w_e_new = w_p_new
        else:
            k_tb = dtb / RPM_TO_RADS
            w_e_new = max(0.0, w_e + dt_s * (t_e - t_acc - t_pump) / (jb + dt_s * k_tb))
        # --- fuel and audit (mid-step speeds)
        fuel_gps = eng.fuel_rate(n_e, t_e, throttle)
        fuel_g += fuel_gps * dt_s
        v_mid, w_e_mid, w_p_mid = 0.5 * (v + v_new), 0.5 * (w_e + w_e_new), 0.5 * (w_p + w_p_new)
        if locked:
            w_e_mid = w_p_mid
        p_eng = t_e * w_e_mid
        acc["engine_work_j"] += p_eng * dt_s
        acc["engine_work_positive_j"] += max(p_eng, 0.0) * dt_s
        acc["accessory_loss_j"] += t_acc * w_e_mid * dt_s
        if not locked:
            acc["tc_loss_j"] += (t_pump * w_e_mid - t_turb * w_p_mid) * dt_s
        acc["cvt_loss_j"] += loss * w_p_mid * dt_s
        rec["oil_temp_c"][k] = oil_c
        if m.oil is not None:
            oil_c = m.oil.step(oil_c, loss * w_p_mid, dt_s)
        acc["brake_energy_j"] += f_brake * v_mid * dt_s
        acc["road_load_work_j"] += f_road * v_mid * dt_s
        acc["fuel_energy_j"] = fuel_g * GASOLINE_LHV_J_PER_G
        # --- record
        t_in = t_e - t_acc if locked else t_turb
        rec["time_s"][k] = t_axis[k]
        rec["target_speed_kmh"][k] = v_ref_all[k] * 3.6
        rec["vehicle_speed_kmh"][k] = v_kmh
        rec["pedal_pct"][k] = pedal
        rec["throttle_pct"][k] = throttle
        rec["ratio"][k] = ratio
        rec["tcc_locked"][k] = float(locked)
        rec["engine_speed_rpm"][k] = n_e
        rec["engine_torque_nm"][k] = t_e
        rec["cvt_input_speed_rpm"][k] = w_p / RPM_TO_RADS
        rec["cvt_input_torque_nm"][k] = t_in
        rec["cvt_loss_nm"][k] = loss
        if w_p < 0.1 or abs(t_in) <= 1e-6:
            eff = 1.0  # no power through the CVT (standing): 100 %, as the paper plots it (Section 6.2)
        else:
            eff = 1.0 - loss / t_in if t_in > 0 else math.nan  # overrun: see cvt_loss_nm
        rec["cvt_efficiency"][k] = eff
        rec["brake_force_n"][k] = f_brake
        rec["fuel_rate_lph"][k] = fuel_gps * 3.6 / m.fuel_density_kg_per_l
        rec["fuel_cumulative_l"][k] = fuel_g / 1000.0 / m.fuel_density_kg_per_l
        v, w_e = v_new, w_e_new
    acc["kinetic_energy_change_j"] = kinetic(v, w_e, v * ratio * i0 / r) - ke0
    return _result(m, cycle, mode, pd.DataFrame(rec), acc)
