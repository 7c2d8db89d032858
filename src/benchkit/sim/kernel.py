"""The forward time loop of ``loop.py``, compiled with numba, for many variants at once.

Step for step the same equations in the same order as :func:`benchkit.sim.loop.simulate_python`
(the readable reference, which this module must match: ``tests/sim/test_kernel.py`` checks
every figure to 1e-9 relative), with every table lookup written out: engine (Eq. 1-3, 5, 36),
torque converter (Eq. 8-14), ratio schedule (Eq. 46, 4, 16), the CVT loss map (Eq. 43-45 with
the extrapolation rules of ``benchkit.maps.lookup``), driver, road load (Eq. 26-30, 47) and
the vehicle (Eq. 23-24, 35). Variants are independent: the outer loop runs them one after the
other, so a variant's result never depends on which others share the call.

The loss map reaches the kernel as :class:`benchkit.maps.lookup.LossTables` (the numbers of a
``MapLookup``), stacked mean, lower, upper; a variant's ``blend`` places its loss between them
(-1 lower, 0 mean, +1 upper).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

RPM_TO_RADS = math.pi / 30.0
G = 9.8

#: per-variant outputs of :func:`run_variants`, in column order
OUT = ("fuel_g", "distance_km", "engine_work_j", "engine_work_positive_j", "accessory_loss_j", "tc_loss_j",
       "cvt_loss_j", "brake_energy_j", "road_load_work_j", "kinetic_energy_change_j", "max_abs_deviation_kmh",
       "sum_sq_deviation_kmh2", "steps_outside_tolerance")
N_SERIES = 17


@intrinsic
def _borrowed(typingctx, arr):
    """A view of ``arr`` that numba does not reference-count (no memory-info pointer).

    Every array handed to a compiled helper is counted up on the way in and down on the way
    out, with atomic instructions, and the time loop hands over some forty arrays a step: that
    counting took half of its time (perf). The tables live in the caller's arguments for the
    whole call, so views of them need no counting.

    Private to this module, and only for arrays that outlive every use of the view: a view must
    never be returned, stored in a container or an array that leaves the call, or made of an
    array allocated in the same function (it would point at freed memory once that is freed).
    ``_run_variant`` makes them of its arguments only and reads them.
    """
    if not isinstance(arr, types.Array):
        raise TypeError(f"_borrowed takes an array, not {arr}")

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return arr(arr), codegen


@njit(cache=True, error_model="numpy")
def _bisect_right(xs, x):
    """Index of the first element > x (Python's bisect.bisect_right) on the increasing ``xs``."""
    lo, hi = 0, xs.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True, error_model="numpy")
def _bisect_left(xs, x):
    """Index of the first element >= x (Python's bisect.bisect_left)."""
    lo, hi = 0, xs.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if xs[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, error_model="numpy")
def _interp1(xs, ys, x):
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    k = _bisect_right(xs, x) - 1
    return ys[k] + (x - xs[k]) / (xs[k + 1] - xs[k]) * (ys[k + 1] - ys[k])


@njit(cache=True, error_model="numpy")
def _bilinear(xs, ys, z, x, y):
    nx, ny = xs.shape[0], ys.shape[0]
    x = min(max(x, xs[0]), xs[nx - 1])
    y = min(max(y, ys[0]), ys[ny - 1])
    i = min(_bisect_right(xs, x) - 1, nx - 2)
    j = min(_bisect_right(ys, y) - 1, ny - 2)
    u = (x - xs[i]) / (xs[i + 1] - xs[i])
    w = (y - ys[j]) / (ys[j + 1] - ys[j])
    return ((1 - u) * (1 - w) * z[i, j] + u * (1 - w) * z[i + 1, j]
            + (1 - u) * w * z[i, j + 1] + u * w * z[i + 1, j + 1])


@njit(cache=True, error_model="numpy")
def _band(L, SHI, KLO, b, s, i, u, mode, j, v, dt):
    """Linear in ratio between grid ratios i, i+1 of band s of bound b (rules 3, 4 in torque)."""
    if mode == 0:
        a = L[b, s, i, j] + v * (L[b, s, i, j + 1] - L[b, s, i, j])
        c = L[b, s, i + 1, j] + v * (L[b, s, i + 1, j + 1] - L[b, s, i + 1, j])
    elif mode == 1:
        nt = L.shape[3]
        a = L[b, s, i, nt - 1] + SHI[b, s, i] * dt
        c = L[b, s, i + 1, nt - 1] + SHI[b, s, i + 1] * dt
    else:
        a = KLO[b, s, i] * dt
        c = KLO[b, s, i + 1] * dt
    return a + u * (c - a)


@njit(cache=True, error_model="numpy")
def _loss_bound(L, SHI, KLO, b, s0, s1, w, i, u, mode, j, v, dt):
    band0 = _band(L, SHI, KLO, b, s0, i, u, mode, j, v, dt)
    if w == 0.0:
        return band0
    band1 = _band(L, SHI, KLO, b, s1, i, u, mode, j, v, dt)
    return band0 + w * (band1 - band0)


@njit(cache=True, error_model="numpy")
def _loss(rule, speeds, edges, rl, tq, L, SHI, KLO, blend, ratio, speed_rpm, torque_nm):
    """CVT torque loss [N·m] (Eq. 43-45, the lookup's rules 1-5), ``blend`` between the bounds.

    The map's arrays come one by one, not in the ``mp`` tuple, and as views without reference
    counting (:func:`_borrowed`): an array taken out of a tuple or handed to a function is
    counted up and down by numba with atomic instructions, about half of the time loop (perf).
    """
    if ratio != ratio or speed_rpm != speed_rpm or torque_nm != torque_nm:
        return math.nan
    t = -torque_nm if torque_nm < 0 else torque_nm  # rule 5
    nt, nr = tq.shape[0], rl.shape[0]
    j, v, dt = 0, 0.0, 0.0
    if t >= tq[nt - 1]:
        mode, dt = 1, t - tq[nt - 1]
    elif t < tq[0]:
        mode, dt = 2, t
    else:
        mode = 0
        j = _bisect_right(tq, t) - 1
        v = (t - tq[j]) / (tq[j + 1] - tq[j])
    r = min(max(ratio, rl[0]), rl[nr - 1])  # rule 1
    i = min(_bisect_right(rl, r) - 1, nr - 2)
    u = (r - rl[i]) / (rl[i + 1] - rl[i])
    if rule == 0:  # piecewise, Eq. 45: n_p <= edge -> lower band
        s0 = _bisect_left(edges, speed_rpm)
        s1, w = s0, 0.0
    else:  # interpolated between band speeds
        ns = speeds.shape[0]
        if ns == 1:
            s0, s1, w = 0, 0, 0.0
        else:
            n = min(max(speed_rpm, speeds[0]), speeds[ns - 1])
            s0 = min(_bisect_right(speeds, n) - 1, ns - 2)
            s1 = s0 + 1
            w = (n - speeds[s0]) / (speeds[s1] - speeds[s0])
    mean = _loss_bound(L, SHI, KLO, 0, s0, s1, w, i, u, mode, j, v, dt)
    if blend == 0.0:
        return mean
    if blend == -1.0:
        return _loss_bound(L, SHI, KLO, 1, s0, s1, w, i, u, mode, j, v, dt)
    if blend == 1.0:
        return _loss_bound(L, SHI, KLO, 2, s0, s1, w, i, u, mode, j, v, dt)
    if blend > 0.0:
        return mean + blend * (_loss_bound(L, SHI, KLO, 2, s0, s1, w, i, u, mode, j, v, dt) - mean)
    return mean + blend * (mean - _loss_bound(L, SHI, KLO, 1, s0, s1, w, i, u, mode, j, v, dt))


@njit(cache=True, error_model="numpy")
def _throttle_for(e_n, e_tmax, e_tmot, torque_nm, n):
    tm = _interp1(e_n, e_tmot, n)
    span = _interp1(e_n, e_tmax, n) - tm
    return min(100.0, max(0.0, 100.0 * (torque_nm - tm) / span))


@njit(cache=True, error_model="numpy")
def _engine_torque(e_n, e_tmax, e_tmot, throttle, n):
    tm = _interp1(e_n, e_tmot, n)
    return tm + throttle / 100.0 * (_interp1(e_n, e_tmax, n) - tm)


@njit(cache=True, error_model="numpy")
def _fuel_rate(f_n, f_t, f_z, cutoff_rpm, n, t, throttle):
    if throttle <= 0.0 and n > cutoff_rpm:
        return 0.0
    return _bilinear(f_n, f_t, f_z, n, t)


@njit(cache=True, error_model="numpy")
def _tc(tc_sr, tc_c, tc_tr, pump_rpm, turbine_rpm):
    if pump_rpm <= 1e-6:
        return 0.0, 0.0, 0.0
    sr = turbine_rpm / pump_rpm
    if sr <= 1.0:
        c = _interp1(tc_sr, tc_c, sr)
        tb = c * pump_rpm * pump_rpm
        return tb, _interp1(tc_sr, tc_tr, sr) * tb, 2.0 * c * pump_rpm
    c = _interp1(tc_sr, tc_c, 1.0 / sr)
    tb = -c * turbine_rpm * turbine_rpm
    return tb, tb, 0.0


@njit(cache=True, error_model="numpy")
def _ratio_for_speed(n_rpm, v_kmh, r, i0, lo, hi):
    if v_kmh <= 0.5:
        return hi
    i = n_rpm * 0.377 * r / (v_kmh * i0)
    return min(hi, max(lo, i))


@njit(cache=True, error_model="numpy")
def _road(f0, f1, f2, v, grade, mass):
    u = v * 3.6
    f = f0 + f1 * u + f2 * u * u
    if v <= 0.0:
        f = 0.0
    return f + G * mass * grade


@njit(cache=True, error_model="numpy")
def _run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, rec, out):
    """Run variant ``q`` (row of ``par``) over the cycle: its outputs into ``out[q]``, its
    series into ``rec`` where ``rec`` has rows (see :func:`run_variants`)."""
    r, j_out, n_wheels, j_wheel, jb, jp, tcc_lock, tcc_unlock, ratio_rate, p_max, t_peak, rho = veh
    kp, ki, lim, force_rate = drv
    dt, v_ref_all, v_ahead_all, a_ref_all, grade_all, tol_lo, tol_hi = cyc
    # every table out of its tuple once, here, as a view without reference counting (_borrowed)
    b = _borrowed
    sx, sy, sz = b(sch[0]), b(sch[1]), b(sch[2])
    e_n, e_tmax, e_tmot, acc_n, acc_t = b(eng[0]), b(eng[1]), b(eng[2]), b(eng[3]), b(eng[4])
    f_n, f_t, f_z, cutoff_rpm, idle_rpm, max_speed = b(eng[5]), b(eng[6]), b(eng[7]), eng[8], eng[9], eng[10]
    tc_sr, tc_c, tc_tr = b(tc[0]), b(tc[1]), b(tc[2])
    rule, m_speeds, m_edges, m_rl, m_tq = mp[0], b(mp[1]), b(mp[2]), b(mp[3]), b(mp[4])
    m_L, m_SHI, m_KLO = b(mp[5]), b(mp[6]), b(mp[7])
    v_ref_all, v_ahead_all, a_ref_all, grade_all = b(v_ref_all), b(v_ahead_all), b(a_ref_all), b(grade_all)
    tol_lo, tol_hi = b(tol_lo), b(tol_hi)
    idle_w = idle_rpm * RPM_TO_RADS
    n = v_ref_all.shape[0]
    record = rec.shape[0] > 0
    mass, i0, r_lo, r_hi, blend, n_scale, f0, f1, f2 = (par[q, 0], par[q, 1], par[q, 2], par[q, 3], par[q, 4],
                                                       par[q, 5], par[q, 6], par[q, 7], par[q, 8])
    m_out = mass + (j_out * i0 ** 2 + n_wheels * j_wheel) / r ** 2
    integral, last_f, first = 0.0, 0.0, True
    fuel_g = 0.0
    e_work = e_pos = acc_l = tc_l = cvt_l = brake_e = road_w = 0.0
    dev_max = dev_sq = 0.0
    outside = 0
    dist, s_prev = 0.0, 0.0
    v = v_ref_all[0]
    ratio = _ratio_for_speed(_bilinear(sx, sy, sz, v * 3.6, 0.0) * n_scale, v * 3.6, r, i0, r_lo, r_hi)
    locked = v * 3.6 >= tcc_lock
    w_e = max(v * ratio * i0 / r, idle_w) if locked else idle_w
    w_p0 = v * ratio * i0 / r
    ke0 = 0.5 * m_out * v * v + 0.5 * jb * w_e * w_e + 0.5 * jp * w_p0 * w_p0
    for k in range(n):
        v_kmh = v * 3.6
        grade = grade_all[k]
        if locked and v_kmh < tcc_unlock:  # TCC (Eq. 13-14)
            locked = False
        elif not locked and v_kmh >= tcc_lock:
            w_p = v * ratio * i0 / r
            tc_l += 0.5 * jb * (w_e * w_e - w_p * w_p)
            w_e, locked = w_p, True
        j_side = (jb + jp) if locked else jp
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        # driver (benchkit.sim.driver.Driver.force)
        f_road_ref = _road(f0, f1, f2, v_ref_all[k], grade, mass)
        ff = m_eff * a_ref_all[k] + f_road_ref
        err = v_ahead_all[k] - v
        integral = max(-lim, min(lim, integral + (v_ref_all[k] - v) * dt))
        if v_ahead_all[k] <= 0.0 and v <= 0.05:
            integral = 0.0
        f_dem = ff + m_eff * (kp * err + ki * integral)
        if not first and force_rate != math.inf:
            step_f = force_rate * dt
            f_dem = max(last_f - step_f, min(last_f + step_f, f_dem))
        first = False
        last_f = f_dem
        f_avail = min(p_max * 0.9 / max(v, 1.0), t_peak * r_hi * i0 / r)
        pedal = min(100.0, max(0.0, 100.0 * f_dem / f_avail))
        target = _ratio_for_speed(_bilinear(sx, sy, sz, v_kmh, pedal) * n_scale, v_kmh, r, i0, r_lo, r_hi)
        step = ratio_rate * dt
        new_ratio = ratio + max(-step, min(step, target - ratio))
        didt = (new_ratio - ratio) / dt
        ratio = new_ratio
        m_eff = m_out + j_side * (ratio * i0 / r) ** 2
        f_road = _road(f0, f1, f2, v, grade, mass)
        a_want = (f_dem - f_road) / m_eff
        f_ratio = j_side * ratio * i0 * i0 * v * didt / (r * r)  # Eq. 35
        gear = ratio * i0 / r
        w_p = v * ratio * i0 / r
        t_pump = t_turb = dtb = 0.0
        if locked:
            n_e = w_p / RPM_TO_RADS
            w_dot = (a_want * ratio + v * didt) * i0 / r
            t_shaft = (f_dem + f_ratio) / gear
            loss = _loss(rule, m_speeds, m_edges, m_rl, m_tq, m_L, m_SHI, m_KLO, blend, ratio, n_e, t_shaft)
            t_acc = _interp1(acc_n, acc_t, n_e)
            throttle = _throttle_for(e_n, e_tmax, e_tmot, t_shaft + loss + t_acc, n_e) if n_e <= max_speed else 0.0
            t_e = _engine_torque(e_n, e_tmax, e_tmot, throttle, n_e)
            t_cvt_in = t_e - t_acc - (jb + jp) * w_dot
            loss = _loss(rule, m_speeds, m_edges, m_rl, m_tq, m_L, m_SHI, m_KLO, blend, ratio, n_e, t_cvt_in)
            f_drive = (t_e - t_acc - loss) * gear - f_ratio
        else:
            n_e, n_t = w_e / RPM_TO_RADS, w_p / RPM_TO_RADS
            t_pump, t_turb, dtb = _tc(tc_sr, tc_c, tc_tr, n_e, n_t)
            t_acc = _interp1(acc_n, acc_t, n_e)
            t_turb_req = (f_dem + f_ratio) / gear
            loss = _loss(rule, m_speeds, m_edges, m_rl, m_tq, m_L, m_SHI, m_KLO, blend, ratio, n_t, t_turb_req)
            t_turb_req += loss
            tr = t_turb / t_pump if t_pump > 1e-9 else 2.0
            t_e_req = max(t_turb_req / tr, 0.0) + t_acc
            t_idle = t_pump + t_acc + jb * (idle_w - w_e) / 0.3
            throttle = max(_throttle_for(e_n, e_tmax, e_tmot, t_e_req, n_e) if pedal > 0 else 0.0, _throttle_for(e_n, e_tmax, e_tmot, t_idle, n_e))
            t_e = _engine_torque(e_n, e_tmax, e_tmot, throttle, n_e)
            loss = _loss(rule, m_speeds, m_edges, m_rl, m_tq, m_L, m_SHI, m_KLO, blend, ratio, n_t, t_turb)
            f_drive = (t_turb - loss) * gear - f_ratio
        f_net = f_drive - f_road
        f_brake = max(0.0, f_net - m_eff * a_want) if pedal <= 0.0 else 0.0
        a = (f_net - f_brake) / m_eff
        v_new = v + a * dt
        if v_new < 0.0:
            v_new = 0.0
            a = -v / dt
            f_brake = max(0.0, f_net - m_eff * a)
        w_p_new = v_new * ratio * i0 / r
        if locked:
            w_e_new = w_p_new
        else:
            k_tb = dtb / RPM_TO_RADS
            w_e_new = max(0.0, w_e + dt * (t_e - t_acc - t_pump) / (jb + dt * k_tb))
        fuel_gps = _fuel_rate(f_n, f_t, f_z, cutoff_rpm, n_e, t_e, throttle)
        fuel_g += fuel_gps * dt
        v_mid, w_e_mid, w_p_mid = 0.5 * (v + v_new), 0.5 * (w_e + w_e_new), 0.5 * (w_p + w_p_new)
        if locked:
            w_e_mid = w_p_mid
        p_eng = t_e * w_e_mid
        e_work += p_eng * dt
        e_pos += max(p_eng, 0.0) * dt
        acc_l += t_acc * w_e_mid * dt
        if not locked:
            tc_l += (t_pump * w_e_mid - t_turb * w_p_mid) * dt
        cvt_l += loss * w_p_mid * dt
        brake_e += f_brake * v_mid * dt
        road_w += f_road * v_mid * dt
        # trace deviation (NEDC tolerance band precomputed) and distance (trapezoid)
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
            rec[k, 0] = k * dt
            rec[k, 1] = v_ref_all[k] * 3.6
            rec[k, 2] = v_kmh
            rec[k, 3] = pedal
            rec[k, 4] = throttle
            rec[k, 5] = ratio
            rec[k, 6] = 1.0 if locked else 0.0
            rec[k, 7] = n_e
            rec[k, 8] = t_e
            rec[k, 9] = w_p / RPM_TO_RADS
            rec[k, 10] = t_in
            rec[k, 11] = loss
            if w_p < 0.1 or abs(t_in) <= 1e-6:
                eff = 1.0
            else:
                eff = 1.0 - loss / t_in if t_in > 0 else math.nan
            rec[k, 12] = eff
            rec[k, 13] = f_brake
            rec[k, 14] = fuel_gps * 3.6 / rho
            rec[k, 15] = fuel_g / 1000.0 / rho
            rec[k, 16] = math.nan
        v, w_e = v_new, w_e_new
    w_p_end = v * ratio * i0 / r
    ke1 = 0.5 * m_out * v * v + 0.5 * jb * w_e * w_e + 0.5 * jp * w_p_end * w_p_end
    o = out[q]
    o[0], o[1], o[2], o[3], o[4], o[5] = fuel_g, dist / 3600.0, e_work, e_pos, acc_l, tc_l
    o[6], o[7], o[8], o[9], o[10], o[11], o[12] = cvt_l, brake_e, road_w, ke1 - ke0, dev_max, dev_sq, outside


@njit(cache=True, error_model="numpy")
def run_variants(par, veh, drv, cyc, eng, tc, sch, mp, record):
    """Run every variant, one after the other; returns ``(out, series)``.

    ``par`` (nv, 9): mass [kg], final drive, ratio min, ratio max, loss blend, schedule speed
    factor, f0 [N], f1 [N/(km/h)], f2 [N/(km/h)²] per variant. ``out`` (nv, len(OUT)).
    ``series`` (steps, 17) of variant 0 when ``record``, else empty (columns as ``loop.SERIES``).
    """
    nv, n = par.shape[0], cyc[1].shape[0]
    out = np.zeros((nv, len(OUT)))
    rec = np.zeros((n if record else 0, N_SERIES))
    none = np.zeros((0, N_SERIES))
    for q in range(nv):
        _run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, rec if q == 0 else none, out)
    return out, rec


@njit(cache=True, error_model="numpy", parallel=True)
def run_variants_threaded(par, veh, drv, cyc, eng, tc, sch, mp):
    """:func:`run_variants` without series, the variants spread over numba's threads
    (``numba.set_num_threads``); each variant's numbers are those of the serial loop."""
    nv = par.shape[0]
    out = np.zeros((nv, len(OUT)))
    none = np.zeros((0, N_SERIES))
    for q in prange(nv):
        _run_variant(q, par, veh, drv, cyc, eng, tc, sch, mp, none, out)
    return out



def warm_up() -> None:
    """Compile the kernel, or load it from numba's cache (``cache=True``), with a one-step run.

    Call it before forking workers so that they inherit the compiled code.
    """
    z1 = np.zeros(2)
    grid = np.ones((2, 2))
    par = np.array([[1000.0, 4.0, 0.5, 2.5, 0.0, 1.0, 100.0, 0.0, 0.03]])
    veh = (0.3, 0.1, 4.0, 1.0, 0.2, 0.05, 20.0, 15.0, 1.0, 1e5, 200.0, 0.745)
    drv = (0.8, 0.08, 3.0, math.inf)
    ax = np.array([0.0, 6000.0])
    cyc = (0.1, z1, z1, z1, z1, z1 - 2.0, z1 + 2.0)
    eng = (ax, np.array([100.0, 150.0]), np.array([-10.0, -30.0]), ax, np.array([4.0, 10.0]), ax,
           np.array([0.0, 100.0]), grid, 1100.0, 750.0, 6000.0)
    tc = (np.array([0.0, 1.0]), np.array([1e-4, 0.0]), np.array([2.0, 1.0]))
    sch = (np.array([0.0, 100.0]), np.array([0.0, 100.0]), grid * 1500.0)
    loss = np.ones((3, 1, 2, 2))
    mp = (0, np.array([2000.0]), np.zeros(0), np.array([0.5, 2.5]), np.array([10.0, 100.0]), loss,
          np.zeros((3, 1, 2)), np.full((3, 1, 2), 0.1))
    run_variants(par, veh, drv, cyc, eng, tc, sch, mp, True)
