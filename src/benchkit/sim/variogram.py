"""benchkit's optimal economic variogram: target CVT input speed over vehicle speed and throttle
opening alpha (Eq. 46, i = i(u_a, alpha)), the table a TCU would hold.

What the paper used AVL Cruise's GSP module for (Section 4.2). First, per vehicle speed u and
demanded wheel power P (a fine grid of shares of the power available at full load), every
ratio of a fine grid inside the range (Eq. 16) is tried: engine speed from Eq. 4; CVT input
torque from the wheel power plus the map's loss (fixed point); engine torque adds the accessory
loss (Eq. 36); fuel from the fuel map (Eq. 5). The cheapest ratio that meets the drivability
limits wins:

* engine speed at least ``min_engine_speed_rpm`` (no lugging) and at most the full-load curve's
  top speed;
* a torque reserve: engine torque at most ``(1 - reserve) T_max(n)``, the reserve shrinking
  linearly from ``reserve_pct`` at zero pedal to 0 at full pedal;
* where no ratio meets them, the ratio with the most power.

Each optimum (n*, T_e*) has a throttle opening, alpha* = Eq. 1 inverted at (n*, T_e*). The table
is then re-indexed from power to throttle: at speed u and throttle alpha the target is the n*
of the optimum whose alpha* is alpha (linear between optima, alpha* made non-decreasing in P).
In steady driving the loop closes on the optimum: the throttle that holds the speed is alpha*,
at which the table asks for n*. At high load the optimum sits on the torque reserve, where one
throttle serves a range of powers at rising speed: there the table keeps the first such optimum
and rises linearly in throttle to the speed of the next, up to full-load power at 100 %.
At closed throttle (overrun) the target is ``coast_speed_rpm``: above the fuel cut-off speed, so the overrun runs with fuel cut. The result is a
:class:`SpeedSchedule` over throttle, so a TCU table from a user (``cvt_schedule`` CSV,
``throttle_pct``) replaces it one for one.
"""

from __future__ import annotations

import numpy as np

from benchkit.sim.engine import RPM_TO_RADS, Engine
from benchkit.sim.interp import bilinear_array
from benchkit.sim.schedule import SpeedSchedule

SPEEDS_KMH = tuple(float(v) for v in range(0, 205, 5))
#: the table's throttle axis [%]
THROTTLES_PCT = tuple(float(p) for p in range(0, 101, 5))
#: shares of the full-load wheel power [%] at which the optimum is found (finer at low power)
POWER_SHARES_PCT = (
    0.25,
    0.5,
    1.0,
    1.5,
    2.0,
    3.0,
    4.0,
    5.0,
    6.5,
    8.0,
    10.0,
    12.5,
    15.0,
    20.0,
    25.0,
    30.0,
    40.0,
    50.0,
    60.0,
    70.0,
    80.0,
    90.0,
    100.0,
)


def _engine_arrays(eng: Engine):
    ns, ts, z = np.array(eng.fuel_speeds_rpm), np.array(eng.fuel_torques_nm), np.array(eng.fuel_g_per_s)

    def fuel_gps(n, t):  # bilinear, held at the map's edges (scipy's RegularGridInterpolator costs 0.6 s to import)
        return bilinear_array(ns, ts, z, n, t)

    def t_max(n):
        return np.interp(n, eng.speeds_rpm, eng.max_torque_nm)

    def t_acc(n):
        a = np.array(eng.accessory, dtype=float)
        return np.interp(n, a[:, 0], a[:, 1])

    return fuel_gps, t_max, t_acc


def evaluate_ratios(
    ratios,
    v_kmh: float,
    wheel_power_w: float,
    *,
    engine: Engine,
    cvt_loss,
    wheel_radius_m: float,
    final_drive_ratio: float,
):
    """Engine speed, engine torque and fuel [g/s] for each ratio at one operating point."""
    fuel_gps, _, t_acc = _engine_arrays(engine)
    ratios = np.asarray(ratios, dtype=float)
    w_p = v_kmh / 3.6 * ratios * final_drive_ratio / wheel_radius_m
    n = w_p / RPM_TO_RADS
    t_out = wheel_power_w / np.maximum(w_p, 1e-6)  # torque the CVT must pass, at its input
    t_in = t_out.copy()
    for _ in range(4):  # fixed point: T_in = T_out + loss(T_in)
        t_in = t_out + np.asarray(cvt_loss(ratios, n, t_in), dtype=float)
    t_e = t_in + t_acc(n)
    return n, t_e, fuel_gps(n, t_e)


def generate_variogram(
    engine: Engine,
    cvt_loss,
    *,
    wheel_radius_m: float,
    final_drive_ratio: float,
    ratio_min: float,
    ratio_max: float,
    force_available,
    speeds_kmh=SPEEDS_KMH,
    throttles_pct=THROTTLES_PCT,
    power_shares_pct=POWER_SHARES_PCT,
    n_ratios: int = 120,
    min_engine_speed_rpm: float = 1200.0,
    reserve_pct: float = 10.0,
    coast_speed_rpm: float = 1300.0,
) -> SpeedSchedule:
    """The optimal economic variogram over vehicle speed x throttle (see module docstring).

    ``force_available(v_mps)`` is the wheel force at full load [N] (the driver's pedal scale).
    """
    _, t_max, _ = _engine_arrays(engine)
    ratios = np.linspace(ratio_min, ratio_max, n_ratios)
    alphas = np.asarray(throttles_pct, dtype=float)
    table = []
    for v in speeds_kmh:
        if v <= 0.0:
            table.append([float(engine.idle_speed_rpm)] * len(alphas))
            continue
        best = [
            _best_speed(
                v,
                share,
                ratios,
                engine,
                cvt_loss,
                wheel_radius_m,
                final_drive_ratio,
                t_max,
                force_available,
                min_engine_speed_rpm,
                reserve_pct,
                coast_speed_rpm,
            )
            for share in power_shares_pct
        ]
        n_opt = np.array([b[0] for b in best])
        a_opt = np.maximum.accumulate(np.array([engine.throttle_for(t, n) for n, t in best]))  # Eq. 1 inverted
        keep = np.concatenate([[True], np.diff(a_opt) > 1e-9])  # strictly increasing for the interpolation
        row = np.interp(alphas, a_opt[keep], n_opt[keep])
        row[alphas <= 0.0] = coast_speed_rpm
        table.append([float(x) for x in row])
    return SpeedSchedule(
        list(map(float, speeds_kmh)), [float(a) for a in alphas], table, source="variogram", axis="throttle_pct"
    )


def _best_speed(
    v, share, ratios, engine, cvt_loss, r, i0, t_max, force_available, n_min, reserve_pct, n_coast
) -> tuple[float, float]:
    """(engine speed [r/min], engine torque [N·m]) of the cheapest ratio for ``share`` % of the
    full-load wheel power at ``v`` km/h."""
    power = share / 100.0 * force_available(v / 3.6) * v / 3.6
    # the optimum often sits on the lugging limit: try the ratio that gives exactly n_min too
    i_at_min = n_min * RPM_TO_RADS * r / (v / 3.6 * i0)
    ratios = np.union1d(ratios, np.clip([i_at_min], ratios[0], ratios[-1]))
    n, t_e, fuel = evaluate_ratios(
        ratios, v, power, engine=engine, cvt_loss=cvt_loss, wheel_radius_m=r, final_drive_ratio=i0
    )
    reserve = reserve_pct / 100.0 * (1.0 - share / 100.0)
    ok = (n >= n_min) & (n <= engine.max_speed_rpm) & (t_e <= (1.0 - reserve) * t_max(n))
    if ok.any():
        k = int(np.argmin(np.where(ok, fuel, np.inf)))
    else:  # nothing meets the limits: the most power the engine can give within its speed range
        inside = n <= engine.max_speed_rpm
        k = int(np.argmax(np.where(inside, t_max(n) * n, -np.inf)))
    return float(n[k]), float(t_e[k])
