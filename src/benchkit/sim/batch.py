"""Many variants of one driveline over one cycle at once: the time loop of ``loop.py``,
vectorised across variants (numpy arrays of shape ``(n_variants,)``).

The physics and the order of operations are those of :func:`benchkit.sim.loop.simulate`, step
for step, energy audit included; ``tests/sim/test_batch.py`` checks that a batch reproduces
single runs. What may vary per variant (:data:`BATCH_PARAMETERS`): test mass, final-drive ratio,
the ratio range, the CVT loss map anywhere between the lower and upper bound maps
(``loss_blend`` in [-1, 1]: -1 lower, 0 mean, +1 upper), a factor on the schedule's target
input speed and a factor on the road-load coefficients. The schedule table itself is the base
driveline's for every variant.

Every operation is element-wise across variants, so a variant's result does not depend on
which other variants share its batch (``tests/sim/test_batch.py`` checks this bit for bit);
the sweep relies on it to give identical results on every backend and chunking.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from benchkit.sim.cycles import Cycle
from benchkit.sim.driver import get_driver
from benchkit.sim.engine import GASOLINE_LHV_J_PER_G, RPM_TO_RADS, Engine
from benchkit.sim.interp import bilinear_array, clip
from benchkit.sim.loop import AUDIT, MAX_DT_S, trace_deviation
from benchkit.sim.model import CvtLoss, Driveline
from benchkit.sim.road import G
from benchkit.sim.schedule import SpeedSchedule
from benchkit.sim.torque_converter import TorqueConverter

#: what may vary per variant, with the base value each defaults to (None: the driveline's)
BATCH_PARAMETERS = {"mass_kg": None, "final_drive_ratio": None, "ratio_min": None, "ratio_max": None,
                    "loss_blend": 0.0, "schedule_speed_scale": 1.0, "road_load_scale": 1.0}
#: the columns of the result, in order
BATCH_COLUMNS = (*BATCH_PARAMETERS, "fuel_l", "distance_km", "l_per_100km", "max_abs_deviation_kmh",
                 "rms_deviation_kmh", "seconds_outside_tolerance", "within_tolerance", *AUDIT,
                 "engine_work_positive_j", "audit_residual")


class _EngineV:
    def __init__(self, e: Engine):
        self.e = e
        self.n, self.tmax, self.tm = np.array(e.speeds_rpm), np.array(e.max_torque_nm), np.array(e.motoring_torque_nm)
        acc = np.array(e.accessory, dtype=float)
        self.acc_n, self.acc_t = acc[:, 0], acc[:, 1]
        self.fz = np.array(e.fuel_g_per_s)

    def torque(self, throttle, n):
        tm = np.interp(n, self.n, self.tm)
        return tm + throttle / 100.0 * (np.interp(n, self.n, self.tmax) - tm)

    def throttle_for(self, t, n):
        tm = np.interp(n, self.n, self.tm)
        return clip(100.0 * (t - tm) / (np.interp(n, self.n, self.tmax) - tm), 0.0, 100.0)

    def accessory(self, n):
        return np.interp(n, self.acc_n, self.acc_t)

    def fuel(self, n, t, throttle):
        f = bilinear_array(self.e.fuel_speeds_rpm, self.e.fuel_torques_nm, self.fz, n, t)
        return np.where((throttle <= 0.0) & (n > self.e.fuel_cutoff_rpm), 0.0, f)


def _tc_torques(tc: TorqueConverter, pump_rpm, turbine_rpm):
    xs, c, trq = np.array(tc.speed_ratio), np.array(tc.pump_coeff), np.array(tc.torque_ratio)
    safe = np.maximum(pump_rpm, 1e-6)
    sr = turbine_rpm / safe
    coeff = np.interp(np.minimum(sr, 1.0), xs, c)
    tb = coeff * pump_rpm * pump_rpm
    tt = np.interp(np.minimum(sr, 1.0), xs, trq) * tb
    dtb = 2.0 * coeff * pump_rpm
    over = sr > 1.0
    c_over = np.interp(1.0 / np.maximum(sr, 1e-9), xs, c)
    tb = np.where(over, -c_over * turbine_rpm * turbine_rpm, tb)
    tt = np.where(over, tb, tt)
    dtb = np.where(over, 0.0, dtb)
    zero = pump_rpm <= 1e-6
    return np.where(zero, 0.0, tb), np.where(zero, 0.0, tt), np.where(zero, 0.0, dtb)


def _target_speed(s: SpeedSchedule, v_kmh, pedal):
    return bilinear_array(s.vehicle_speeds_kmh, s.throttles_pct, s.input_speed_rpm, v_kmh, pedal)


def _ratio_for(n_rpm, v_kmh, r, i0, lo, hi):
    i = n_rpm * 0.377 * r / (np.maximum(v_kmh, 1e-9) * i0)
    return np.where(v_kmh <= 0.5, hi, clip(i, lo, hi))


def simulate_batch(base: Driveline, cycle: Cycle, mode: str = "driver", *, mass_kg=None, final_drive_ratio=None,
                   loss_blend=None, lower_loss: CvtLoss | None = None, upper_loss: CvtLoss | None = None,
                   ratio_min=None, ratio_max=None, schedule_speed_scale=None, road_load_scale=None,
                   dt_s: float = 0.1) -> pd.DataFrame:
    """Run every variant over ``cycle``; one row per variant, columns :data:`BATCH_COLUMNS`.

    Parameters
    ----------
    base : the driveline every variant starts from
    cycle, mode : the cycle and the driver (``benchkit.sim.driver``)
    mass_kg, final_drive_ratio, ratio_min, ratio_max : per-variant values [kg], [-]; None: the base's
    loss_blend : position between the bound maps [-], -1 lower, 0 mean, +1 upper
    lower_loss, upper_loss : lookups of the bound maps; needed where ``loss_blend`` is not 0
    schedule_speed_scale : factor on the schedule's target CVT input speed [-]
    road_load_scale : factor on the road-load coefficients f0, f1, f2 [-]
    dt_s : time step [s], at most :data:`MAX_DT_S`

    ``cvt_loss`` of ``base`` and ``lower_loss`` / ``upper_loss`` must accept arrays (the map
    lookup does).
    """
    if not 0.0 < dt_s <= MAX_DT_S:
        raise ValueError(f"time step dt_s = {dt_s:g} s: benchkit's forward model needs 0 < dt_s <= {MAX_DT_S:g} s")
    m = base
    if m.oil is not None or m.cvt_loss_oil is not None:
        raise ValueError("simulate_batch does not model oil temperature; use simulate for such a driveline")
    given = {"mass_kg": mass_kg, "final_drive_ratio": final_drive_ratio, "ratio_min": ratio_min,
             "ratio_max": ratio_max, "loss_blend": loss_blend, "schedule_speed_scale": schedule_speed_scale,
             "road_load_scale": road_load_scale}
    nv = max((len(np.atleast_1d(a)) for a in given.values() if a is not None), default=1)

    def per_variant(name):
        value = given[name]
        if value is None:
            value = BATCH_PARAMETERS[name] if BATCH_PARAMETERS[name] is not None else getattr(m, name)
        return np.broadcast_to(np.asarray(value, float), (nv,)).copy()

    mass, i0, r_lo, r_hi, blend, n_scale, rl_scale = (per_variant(k) for k in BATCH_PARAMETERS)
    if (blend != 0).any() and (lower_loss is None or upper_loss is None):
        raise ValueError("loss_blend needs lower_loss and upper_loss")
    if (r_lo >= r_hi).any():
        j = int(np.flatnonzero(r_lo >= r_hi)[0])
        raise ValueError(f"variant {j}: ratio_min {r_lo[j]:g} must be below ratio_max {r_hi[j]:g}")

    def loss(ratio, n, t):
        mean = np.asarray(m.cvt_loss(ratio, n, t), float)
        if not (blend != 0).any():
            return mean
        up = np.asarray(upper_loss(ratio, n, t), float)
        lo = np.asarray(lower_loss(ratio, n, t), float)
        return np.where(blend >= 0, mean + blend * (up - mean), mean + blend * (mean - lo))

    eng = _EngineV(m.engine)
    e = m.engine
    p = get_driver(mode)
    n = int(round(cycle.duration_s / dt_s)) + 1
    t_axis = np.arange(n) * dt_s
    v_ref_all = np.interp(t_axis, cycle.time_s, cycle.speed_kmh) / 3.6
    v_ahead_all = np.interp(t_axis + p.look_ahead_s, cycle.time_s, cycle.speed_kmh) / 3.6
    a_ref_all = np.gradient(v_ref_all, dt_s)
    grade_all = np.interp(t_axis, cycle.time_s, cycle.grade)
    r = m.wheel_radius_m
    m_out = mass + (m.j_cvt_output_kgm2 * i0**2 + m.n_wheels * m.j_wheel_kgm2) / r**2
    jb, jp = m.j_engine_kgm2, m.j_cvt_input_kgm2
    idle_w = e.idle_speed_rpm * RPM_TO_RADS
    f0, f1, f2 = rl_scale * m.road.f0_n, rl_scale * m.road.f1_n_per_kmh, rl_scale * m.road.f2_n_per_kmh2
    p_max, t_peak = m.peak_power_w(), m.peak_torque_nm()

    def road(v_, grade):  # as RoadLoad.force (Eq. 26-30, 47)
        u = v_ * 3.6
        f = np.where(v_ <= 0.0, 0.0, f0 + f1 * u + f2 * u * u)
        return f + G * mass * grade

    def target_ratio(v_kmh, pedal):  # Eq. 46, 4, 16
        return _ratio_for(_target_speed(m.schedule, v_kmh, pedal) * n_scale, v_kmh, r, i0, r_lo, r_hi)

    def kinetic(v_, w_e_, w_p_):
        return 0.5 * m_out * v_ * v_ + 0.5 * jb * w_e_ * w_e_ + 0.5 * jp * w_p_ * w_p_

    v = np.full(nv, float(v_ref_all[0]))
    ratio = target_ratio(v * 3.6, np.zeros(nv))
    locked = v * 3.6 >= m.tcc_lock_kmh
    w_e = np.where(locked, np.maximum(v * ratio * i0 / r, idle_w), idle_w)
    integral, last_f = np.zeros(nv), np.zeros(nv)
    fuel_g = np.zeros(nv)
    acc = {k: np.zeros(nv) for k in (*AUDIT, "engine_work_positive_j")}
    ke0 = kinetic(v, w_e, v * ratio * i0 / r)
    speed_rec = np.zeros((n, nv))
    for k in range(n):
        v_kmh = v * 3.6
        grade = grade_all[k]
        unlock = locked & (v_kmh < m.tcc_unlock_kmh)
        lock = ~locked & (v_kmh >= m.tcc_lock_kmh)
        locked = (locked & ~unlock) | lock
        w_lock = v * ratio * i0 / r
        acc["tc_loss_j"] += np.where(lock, 0.5 * jb * (w_e * w_e - w_lock * w_lock), 0.0)  # lock-up slip energy
        w_e = np.where(lock, w_lock, w_e)
        j_side = np.where(locked, jb + jp, jp)
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        # driver (as benchkit.sim.driver.Driver.force)
        ff = m_eff * a_ref_all[k] + road(np.full(nv, v_ref_all[k]), grade)
        err = v_ahead_all[k] - v
        integral = clip(integral + (v_ref_all[k] - v) * dt_s, -p.integral_limit_mps_s, p.integral_limit_mps_s)
        integral = np.where((v_ahead_all[k] <= 0.0) & (v <= 0.05), 0.0, integral)
        f_dem = ff + m_eff * (p.kp_per_s * err + p.ki_per_s2 * integral)
        if k > 0 and p.force_rate_n_per_s != float("inf"):
            step_f = p.force_rate_n_per_s * dt_s
            f_dem = clip(f_dem, last_f - step_f, last_f + step_f)
        last_f = f_dem
        f_avail = np.minimum(p_max * 0.9 / np.maximum(v, 1.0), t_peak * r_hi * i0 / r)
        pedal = clip(100.0 * f_dem / f_avail, 0.0, 100.0)
        target = target_ratio(v_kmh, pedal)
        step = m.ratio_rate_per_s * dt_s
        new_ratio = ratio + clip(target - ratio, -step, step)
        didt = (new_ratio - ratio) / dt_s
        ratio = new_ratio
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        f_road = road(v, grade)
        a_want = (f_dem - f_road) / m_eff
        f_ratio = j_side * ratio * i0 * i0 * v * didt / (r * r)
        gear = ratio * i0 / r
        w_p = v * ratio * i0 / r
        zeros = np.zeros(nv)
        n_l = w_p / RPM_TO_RADS
        w_dot_l = (a_want * ratio + v * didt) * i0 / r
        n_u, n_t = w_e / RPM_TO_RADS, w_p / RPM_TO_RADS
        if locked.any():  # the locked branch (variants follow one trace, so mostly all or none)
            t_shaft = (f_dem + f_ratio) / gear
            loss_l = loss(ratio, n_l, t_shaft)
            t_acc_l = eng.accessory(n_l)
            thr_l = np.where(n_l <= e.max_speed_rpm, eng.throttle_for(t_shaft + loss_l + t_acc_l, n_l), 0.0)
            te_l = eng.torque(thr_l, n_l)
            loss_l = loss(ratio, n_l, te_l - t_acc_l - (jb + jp) * w_dot_l)
            fd_l = (te_l - t_acc_l - loss_l) * gear - f_ratio
        else:
            t_acc_l = thr_l = te_l = fd_l = loss_l = zeros
        if not locked.all():  # the unlocked branch
            t_pump, t_turb, dtb = _tc_torques(m.torque_converter, n_u, n_t)
            t_acc_u = eng.accessory(n_u)
            t_turb_req = (f_dem + f_ratio) / gear
            t_turb_req = t_turb_req + loss(ratio, n_t, t_turb_req)
            tr = np.where(t_pump > 1e-9, t_turb / np.where(t_pump > 1e-9, t_pump, 1.0), 2.0)
            te_req = np.maximum(t_turb_req / tr, 0.0) + t_acc_u
            t_idle = t_pump + t_acc_u + jb * (idle_w - w_e) / 0.3
            thr_u = np.maximum(np.where(pedal > 0, eng.throttle_for(te_req, n_u), 0.0), eng.throttle_for(t_idle, n_u))
            te_u = eng.torque(thr_u, n_u)
            loss_u = loss(ratio, n_t, t_turb)
            fd_u = (t_turb - loss_u) * gear - f_ratio
        else:
            t_pump = t_turb = dtb = t_acc_u = thr_u = te_u = fd_u = loss_u = zeros
        # merge
        n_e = np.where(locked, n_l, n_u)
        throttle = np.where(locked, thr_l, thr_u)
        t_e = np.where(locked, te_l, te_u)
        t_acc = np.where(locked, t_acc_l, t_acc_u)
        f_drive = np.where(locked, fd_l, fd_u)
        loss_now = np.where(locked, loss_l, loss_u)
        f_net = f_drive - f_road
        f_brake = np.where(pedal <= 0.0, np.maximum(0.0, f_net - m_eff * a_want), 0.0)
        a = (f_net - f_brake) / m_eff
        v_new = v + a * dt_s
        stop = v_new < 0.0  # the brake holds the car; it cannot push it backwards
        v_new = np.where(stop, 0.0, v_new)
        f_brake = np.where(stop, np.maximum(0.0, f_net - m_eff * (-v / dt_s)), f_brake)
        w_p_new = v_new * ratio * i0 / r
        k_tb = np.where(locked, 0.0, dtb / RPM_TO_RADS)
        w_e_new = np.where(locked, w_p_new,
                           np.maximum(0.0, w_e + dt_s * (t_e - t_acc - t_pump) / (jb + dt_s * k_tb)))
        fuel_g += eng.fuel(n_e, t_e, throttle) * dt_s
        # energy audit (mid-step speeds), as in loop.simulate
        w_p = v * ratio * i0 / r
        v_mid, w_p_mid = 0.5 * (v + v_new), 0.5 * (w_p + w_p_new)
        w_e_mid = np.where(locked, w_p_mid, 0.5 * (w_e + w_e_new))
        p_eng = t_e * w_e_mid
        acc["engine_work_j"] += p_eng * dt_s
        acc["engine_work_positive_j"] += np.maximum(p_eng, 0.0) * dt_s
        acc["accessory_loss_j"] += t_acc * w_e_mid * dt_s
        acc["tc_loss_j"] += np.where(locked, 0.0, t_pump * w_e_mid - t_turb * w_p_mid) * dt_s
        acc["cvt_loss_j"] += loss_now * w_p_mid * dt_s
        acc["brake_energy_j"] += f_brake * v_mid * dt_s
        acc["road_load_work_j"] += f_road * v_mid * dt_s
        speed_rec[k] = v_kmh
        v, w_e = v_new, w_e_new
    acc["fuel_energy_j"] = fuel_g * GASOLINE_LHV_J_PER_G
    acc["kinetic_energy_change_j"] = kinetic(v, w_e, v * ratio * i0 / r) - ke0
    fuel_l = fuel_g / 1000.0 / m.fuel_density_kg_per_l
    cols = {"mass_kg": mass, "final_drive_ratio": i0, "ratio_min": r_lo, "ratio_max": r_hi, "loss_blend": blend,
            "schedule_speed_scale": n_scale, "road_load_scale": rl_scale, "fuel_l": fuel_l}
    # per variant on a contiguous copy: the same summation whatever the batch holds
    speeds = [np.ascontiguousarray(speed_rec[:, j]) for j in range(nv)]
    dist = np.array([np.trapezoid(s_, t_axis) / 3600.0 for s_ in speeds])
    cols["distance_km"] = dist
    cols["l_per_100km"] = np.where(dist > 0, 100.0 * fuel_l / np.where(dist > 0, dist, 1.0), np.nan)
    traces = [trace_deviation(t_axis, s_, v_ref_all * 3.6) for s_ in speeds]
    for key in ("max_abs_deviation_kmh", "rms_deviation_kmh", "seconds_outside_tolerance", "within_tolerance"):
        cols[key] = [t[key] for t in traces]
    cols.update(acc)
    out = sum(acc[k] for k in AUDIT[2:])
    cols["audit_residual"] = (acc["engine_work_j"] - out) / np.maximum(acc["engine_work_positive_j"], 1.0)
    return pd.DataFrame(cols, columns=list(BATCH_COLUMNS))
