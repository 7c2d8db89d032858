"""The forward time loop, the only one benchkit has: driver -> throttle -> ratio schedule -> TC ->
CVT -> vehicle, for one or many variants of a driveline. One numba source (``benchkit.jit``):
``simulate(..., implementation="python")`` runs this very code as plain Python.

Forward (driver in the loop): the car accelerates from the torque its engine makes through the
torque converter and the CVT, not from the trace. Each step of ``dt_s``:

1. the driver turns the speed error into a demanded wheel force; the pedal is that force over the
   force available at full load (``benchkit.sim.physics.driver_force_n``);
2. the ratio schedule gives the target CVT input speed from the vehicle speed and the throttle
   opening alpha (Eq. 46, i = i(u_a, alpha)), hence the target ratio (Eq. 4, 16), which the
   ratio follows first-order (``Driveline.ratio_time_constant_s``) within the ratio-rate limit.
   The throttle is the controller's output of this step, which depends on the ratio: benchkit
   breaks that algebraic loop as a TCU does, by reading the throttle of the previous step
   through a first-order filter (``Driveline.throttle_filter_s``; unfiltered, the inertia torque
   of a ratio change fed back into the throttle and the loop cycled at the rate limit). A
   schedule keyed by pedal is looked up with this step's pedal;
3. the throttle controller inverts the driveline for the demanded force (Eq. 1, 35, map loss)
   and clips the throttle to 0..100 %; closed throttle above the cut-off speed cuts fuel; the
   brake takes what the closed throttle cannot;
4. locked TCC (Eq. 13-14, 35): engine and CVT input turn together; unlocked (Eq. 8-12): the
   engine speed is a state, integrated semi-implicitly against the pump torque. At standstill
   with the brake held a ``neutral`` standstill opens the forward clutch: the engine idles
   against the stated drag at the pump instead of the stalled converter;
5. the vehicle (Eq. 23-24, 35) integrates; fuel (Eq. 5-7) and the oil temperature integrate.

Power terms of the energy audit use the mid-step speeds, so that the work of the forces equals
the change of kinetic energy of the discrete update. Variants are independent: a variant's
result never depends on which others share the call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from benchkit.jit import borrowed, jit
from benchkit.sim.kernel_inputs import (
    N_SERIES,
    O_ACCESSORY_J,
    O_BRAKE_J,
    O_CVT_LOSS_J,
    O_DISTANCE_KM,
    O_ENGINE_WORK_J,
    O_ENGINE_WORK_POSITIVE_J,
    O_FUEL_G,
    O_KINETIC_J,
    O_MAX_DEV_KMH,
    O_ROAD_J,
    O_STEPS_OUTSIDE,
    O_SUM_SQ_DEV,
    O_TC_LOSS_J,
    OUT,
    P_BLEND,
    P_F0,
    P_F1,
    P_F2,
    P_FINAL_DRIVE,
    P_MASS,
    P_RATIO_MAX,
    P_RATIO_MIN,
    P_SCHEDULE_SCALE,
    S_BRAKE_N,
    S_CVT_EFF,
    S_CVT_IN_NM,
    S_CVT_IN_RPM,
    S_CVT_LOSS_NM,
    S_ENGINE_NM,
    S_ENGINE_RPM,
    S_FUEL_CUM_L,
    S_FUEL_LPH,
    S_OIL_C,
    S_PEDAL,
    S_RATIO,
    S_SPEED_KMH,
    S_TARGET_KMH,
    S_TCC,
    S_THROTTLE,
    S_TIME,
)
from benchkit.sim.physics import (
    RPM_TO_RADS,
    bilinear,
    converter_torques,
    cvt_loss_nm,
    driver_force_n,
    engine_torque_nm,
    force_available_n,
    fuel_rate_gps,
    interp1,
    oil_step_c,
    ratio_for_speed,
    road_force_n,
    throttle_for_torque,
)

_view = borrowed()

#: the idle-speed controller's time constant [s]
IDLE_TAU_S = 0.3


@jit
def run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, oil, rec, out):
    """Run variant ``q`` (row ``q`` of ``par``) over the cycle: its outputs into ``out[q]``, its
    series into ``rec`` where ``rec`` has rows (see :func:`run_variants`)."""
    r, jb, jp = veh.wheel_radius_m, veh.j_engine_kgm2, veh.j_cvt_input_kgm2
    dt = cyc.dt_s
    # every table out of its record once, here, as a view without reference counting (jit.borrowed)
    b = _view
    sch_v, sch_a, sch_n = b(sch.vehicle_speeds_kmh), b(sch.axis_pct), b(sch.input_speed_rpm)
    e_n, e_a, e_t = b(eng.throttle_speeds_rpm), b(eng.throttle_axis_pct), b(eng.throttle_torque_nm)
    acc_n, acc_t = b(eng.accessory_speeds_rpm), b(eng.accessory_torque_nm)
    f_n, f_t, f_z = b(eng.fuel_speeds_rpm), b(eng.fuel_torques_nm), b(eng.fuel_g_per_s)
    tc_sr, tc_c, tc_tr = b(tc.speed_ratio), b(tc.pump_coeff), b(tc.torque_ratio)
    m_speeds, m_edges, m_rl, m_tq = b(mp.speeds_rpm), b(mp.edges_rpm), b(mp.ratios), b(mp.torques_nm)
    m_L, m_SHI, m_KLO = b(mp.loss_nm), b(mp.slope_hi), b(mp.k_lo)
    v_ref_all, v_ahead_all, a_ref_all, grade_all = b(cyc.v_ref_mps), b(cyc.v_ahead_mps), b(cyc.a_ref_mps2), b(cyc.grade)
    tol_lo, tol_hi = b(cyc.band_lo_kmh), b(cyc.band_hi_kmh)
    rule, w_interp = mp.rule, mp.interp_weight
    idle_w = eng.idle_speed_rpm * RPM_TO_RADS
    n = v_ref_all.shape[0]
    record = rec.shape[0] > 0
    mass, i0 = par[q, P_MASS], par[q, P_FINAL_DRIVE]
    r_lo, r_hi, blend, n_scale = par[q, P_RATIO_MIN], par[q, P_RATIO_MAX], par[q, P_BLEND], par[q, P_SCHEDULE_SCALE]
    f0, f1, f2 = par[q, P_F0], par[q, P_F1], par[q, P_F2]
    m_out = mass + (veh.j_cvt_output_kgm2 * i0**2 + veh.n_wheels * veh.j_wheel_kgm2) / r**2  # Eq. 24, 35
    oil_on = oil.enabled != 0.0
    oil_k = oil.loss_per_k if oil_on else 0.0
    oil_c = oil.initial_c if oil_on else math.nan
    integral, last_f, first = 0.0, 0.0, True
    fuel_g = 0.0
    e_work = e_pos = acc_l = tc_l = cvt_l = brake_e = road_w = 0.0
    dev_max = dev_sq = 0.0
    outside = 0
    dist, s_prev = 0.0, 0.0
    v = v_ref_all[0]
    throttle_seen = 0.0  # the throttle as the TCU reads it: its last sample, first-order filtered
    ratio = ratio_for_speed(bilinear(sch_v, sch_a, sch_n, v * 3.6, 0.0) * n_scale, v * 3.6, r, i0, r_lo, r_hi)
    locked = v * 3.6 >= veh.tcc_lock_kmh
    w_e = max(v * ratio * i0 / r, idle_w) if locked else idle_w
    w_p0 = v * ratio * i0 / r
    ke0 = 0.5 * m_out * v * v + 0.5 * jb * w_e * w_e + 0.5 * jp * w_p0 * w_p0
    for k in range(n):
        v_kmh = v * 3.6
        # --- TCC lock / unlock (Eq. 13-14)
        if locked and v_kmh < veh.tcc_unlock_kmh:
            locked = False
        elif not locked and v_kmh >= veh.tcc_lock_kmh:
            w_p = v * ratio * i0 / r
            tc_l += 0.5 * jb * (w_e * w_e - w_p * w_p)  # clutch slip energy of the lock-up
            w_e, locked = w_p, True
        j_side = (jb + jp) if locked else jp
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2  # Eq. 35
        # --- driver: demanded wheel force and pedal
        ff = m_eff * a_ref_all[k] + road_force_n(f0, f1, f2, v_ref_all[k], grade_all[k], mass)
        f_dem, integral, last_f = driver_force_n(
            drv.kp_per_s,
            drv.ki_per_s2,
            drv.integral_limit_mps_s,
            drv.force_rate_n_per_s,
            integral,
            last_f,
            first,
            v,
            v_ref_all[k],
            v_ahead_all[k],
            ff,
            m_eff,
            dt,
        )
        first = False
        f_avail = force_available_n(veh.peak_power_w, veh.peak_torque_nm, r_hi, i0, r, v)
        pedal = min(100.0, max(0.0, 100.0 * f_dem / f_avail))
        # --- ratio schedule i(u_a, alpha) (Eq. 46, 4, 16): the TCU's filtered throttle of the last
        # step, the ratio following its target first-order, rate limited
        alpha = pedal if sch.by_pedal else throttle_seen
        target = ratio_for_speed(bilinear(sch_v, sch_a, sch_n, v_kmh, alpha) * n_scale, v_kmh, r, i0, r_lo, r_hi)
        step = veh.ratio_rate_per_s * dt
        move = (
            (target - ratio) * min(1.0, dt / veh.ratio_time_constant_s)
            if veh.ratio_time_constant_s > 0
            else target - ratio
        )
        new_ratio = ratio + max(-step, min(step, move))
        didt = (new_ratio - ratio) / dt
        ratio = new_ratio
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        f_road = road_force_n(f0, f1, f2, v, grade_all[k], mass)
        a_want = (f_dem - f_road) / m_eff
        f_ratio = j_side * ratio * i0 * i0 * v * didt / (r * r)  # Eq. 35, di/dt term
        gear = ratio * i0 / r  # wheel force per N·m at the CVT input
        w_p = v * ratio * i0 / r
        t_pump = t_turb = dtb = 0.0
        t_out = (f_dem + f_ratio) / gear  # torque the CVT output must see, referred to its input
        if locked:
            n_e = n_in = w_p / RPM_TO_RADS
        else:
            n_e, n_in = w_e / RPM_TO_RADS, w_p / RPM_TO_RADS
        # the throttle request takes the loss at the torque the output needs; the small error (the
        # loss of the loss) is left to the driver's PI
        loss_req = cvt_loss_nm(
            rule,
            m_speeds,
            m_edges,
            m_rl,
            m_tq,
            m_L,
            m_SHI,
            m_KLO,
            blend,
            w_interp,
            oil_k,
            oil.ref_c,
            oil_c,
            oil.law,
            ratio,
            n_in,
            t_out,
        )
        t_acc = interp1(acc_n, acc_t, n_e)  # Eq. 36
        if locked:
            w_dot = (a_want * ratio + v * didt) * i0 / r
            throttle = 0.0
            if n_e <= eng.max_speed_rpm:
                throttle = throttle_for_torque(e_n, e_a, e_t, t_out + loss_req + t_acc, n_e)
            t_e = engine_torque_nm(e_n, e_a, e_t, throttle, n_e)  # Eq. 1
            t_cvt = t_e - t_acc - (jb + jp) * w_dot  # the engine's torque less what spins up the input side
        else:
            if veh.standstill_neutral != 0.0 and v <= 0.05 and pedal <= 0.0:
                t_pump = veh.standstill_drag_nm  # forward clutch open: the pump turns against its drag
            else:
                t_pump, t_turb, dtb = converter_torques(tc_sr, tc_c, tc_tr, n_e, n_in)  # Eq. 8-12
            tr = t_turb / t_pump if t_pump > 1e-9 and t_turb != 0.0 else 2.0
            t_e_req = max((t_out + loss_req) / tr, 0.0) + t_acc
            t_idle = t_pump + t_acc + jb * (idle_w - w_e) / IDLE_TAU_S  # idle-speed control
            throttle = throttle_for_torque(e_n, e_a, e_t, t_idle, n_e)
            if pedal > 0.0:
                throttle = max(throttle, throttle_for_torque(e_n, e_a, e_t, t_e_req, n_e))
            t_e = engine_torque_nm(e_n, e_a, e_t, throttle, n_e)  # Eq. 1
            t_cvt = t_turb
        loss = cvt_loss_nm(
            rule,
            m_speeds,
            m_edges,
            m_rl,
            m_tq,
            m_L,
            m_SHI,
            m_KLO,
            blend,
            w_interp,
            oil_k,
            oil.ref_c,
            oil_c,
            oil.law,
            ratio,
            n_in,
            t_cvt,
        )
        f_drive = (((t_e - t_acc) if locked else t_turb) - loss) * gear - f_ratio
        f_net = f_drive - f_road
        # the driver brakes (foot off the accelerator) when the car would go faster than wanted:
        # on overrun beyond what the closed throttle gives, or against creep at low speed
        f_brake = max(0.0, f_net - m_eff * a_want) if pedal <= 0.0 else 0.0
        a = (f_net - f_brake) / m_eff  # Eq. 23, 35
        v_new = v + a * dt
        if v_new < 0.0:  # the brake holds the car; it cannot push it backwards
            v_new = 0.0
            a = -v / dt
            f_brake = max(0.0, f_net - m_eff * a)
        # --- engine speed state
        w_p_new = v_new * ratio * i0 / r
        if locked:
            w_e_new = w_p_new
        else:
            k_tb = dtb / RPM_TO_RADS
            w_e_new = max(0.0, w_e + dt * (t_e - t_acc - t_pump) / (jb + dt * k_tb))
        # --- fuel (Eq. 5-7) and the energy audit (mid-step speeds)
        fuel_gps = fuel_rate_gps(f_n, f_t, f_z, eng.fuel_cutoff_rpm, n_e, t_e, throttle)
        fuel_g += fuel_gps * dt
        v_mid, w_e_mid, w_p_mid = 0.5 * (v + v_new), 0.5 * (w_e + w_e_new), 0.5 * (w_p + w_p_new)
        if locked:
            w_e_mid = w_p_mid
        p_eng = t_e * w_e_mid
        e_work += p_eng * dt
        e_pos += max(p_eng, 0.0) * dt
        acc_l += t_acc * w_e_mid * dt
        tc_w = 0.0 if locked else t_pump * w_e_mid - t_turb * w_p_mid  # the converter's slip heat [W]
        tc_l += tc_w * dt
        cvt_l += loss * w_p_mid * dt
        brake_e += f_brake * v_mid * dt
        road_w += f_road * v_mid * dt
        # --- trace deviation (NEDC tolerance band precomputed) and distance (trapezoid)
        d = v_kmh - v_ref_all[k] * 3.6
        dev_max = max(dev_max, abs(d))
        dev_sq += d * d
        if v_kmh < tol_lo[k] or v_kmh > tol_hi[k]:
            outside += 1
        if k > 0:
            dist += dt * (v_kmh + s_prev) / 2.0
        s_prev = v_kmh
        if record:
            t_in = t_e - t_acc if locked else t_turb
            rec[k, S_TIME] = k * dt
            rec[k, S_TARGET_KMH] = v_ref_all[k] * 3.6
            rec[k, S_SPEED_KMH] = v_kmh
            rec[k, S_PEDAL] = pedal
            rec[k, S_THROTTLE] = throttle
            rec[k, S_RATIO] = ratio
            rec[k, S_TCC] = 1.0 if locked else 0.0
            rec[k, S_ENGINE_RPM] = n_e
            rec[k, S_ENGINE_NM] = t_e
            rec[k, S_CVT_IN_RPM] = w_p / RPM_TO_RADS
            rec[k, S_CVT_IN_NM] = t_in
            rec[k, S_CVT_LOSS_NM] = loss
            if w_p < 0.1 or abs(t_in) <= 1e-6:
                eff = 1.0  # no power through the CVT (standing): 100 %, as the paper plots it
            else:
                eff = 1.0 - loss / t_in if t_in > 0 else math.nan  # overrun: see cvt_loss_nm
            rec[k, S_CVT_EFF] = eff
            rec[k, S_BRAKE_N] = f_brake
            rec[k, S_FUEL_LPH] = fuel_gps * 3.6 / veh.fuel_density_kg_per_l
            rec[k, S_FUEL_CUM_L] = fuel_g / 1000.0 / veh.fuel_density_kg_per_l
            rec[k, S_OIL_C] = oil_c
        if oil_on:
            # the converter runs in the transmission's fluid: its slip heat warms the oil with the CVT's loss
            oil_c = oil_step_c(
                oil_c,
                loss * w_p_mid + tc_w,
                dt,
                oil.heat_capacity_j_per_k,
                oil.warmer_w_per_k,
                oil.coolant_c,
                oil.cooler_w_per_k,
                oil.cooler_open_w_per_k,
                oil.thermostat_c,
                oil.ambient_c,
                oil.cooler_w_per_k_per_kmh,
                v * 3.6,
            )
        throttle_seen += (
            (throttle - throttle_seen) * min(1.0, dt / veh.throttle_filter_s)
            if veh.throttle_filter_s > 0
            else throttle - throttle_seen
        )
        v, w_e = v_new, w_e_new
    w_p_end = v * ratio * i0 / r
    ke1 = 0.5 * m_out * v * v + 0.5 * jb * w_e * w_e + 0.5 * jp * w_p_end * w_p_end
    out[q, O_FUEL_G] = fuel_g
    out[q, O_DISTANCE_KM] = dist / 3600.0
    out[q, O_ENGINE_WORK_J] = e_work
    out[q, O_ENGINE_WORK_POSITIVE_J] = e_pos
    out[q, O_ACCESSORY_J] = acc_l
    out[q, O_TC_LOSS_J] = tc_l
    out[q, O_CVT_LOSS_J] = cvt_l
    out[q, O_BRAKE_J] = brake_e
    out[q, O_ROAD_J] = road_w
    out[q, O_KINETIC_J] = ke1 - ke0
    out[q, O_MAX_DEV_KMH] = dev_max
    out[q, O_SUM_SQ_DEV] = dev_sq
    out[q, O_STEPS_OUTSIDE] = outside


@jit(entry=True)
def run_variants(par, veh, drv, cyc, eng, tc, sch, mp, oil, record):
    """Run every variant, one after the other; returns ``(out, series)``.

    ``par`` (nv, len(PAR)): per-variant parameters (``kernel_inputs.PAR``). ``out`` (nv, len(OUT)).
    ``series`` (steps, N_SERIES) of variant 0 when ``record``, else empty (``kernel_inputs.SERIES``).
    """
    nv, n = par.shape[0], cyc.v_ref_mps.shape[0]
    out = np.zeros((nv, len(OUT)))
    rec = np.zeros((n if record else 0, N_SERIES))
    none = np.zeros((0, N_SERIES))
    for q in range(nv):
        run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, oil, rec if q == 0 else none, out)
    return out, rec


@jit(entry=True, parallel=True)
def run_variants_threaded(par, veh, drv, cyc, eng, tc, sch, mp, oil):
    """:func:`run_variants` without series, the variants spread over numba's threads
    (``numba.set_num_threads``); each variant's numbers are those of the serial loop."""
    nv = par.shape[0]
    out = np.zeros((nv, len(OUT)))
    none = np.zeros((0, N_SERIES))
    for q in prange(nv):
        run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, oil, none, out)
    return out
