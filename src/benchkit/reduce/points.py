"""CVT loss and efficiency per run (Eq. 39-42) and per test point (statistics of repeats).

Readings adopted (``docs/paper-readings.md``):

* Eq. 39/42: CVT output torque = T_dc + T_dc,loss (the output equipment sits between the CVT
  and the output sensor). Eq. 41 prints ``-``; it contradicts 39 and 42 and is not used.
* Eq. 42's ratio i is the *measured* ratio n_in / (n_out i0) over the steady window, so
  Eq. 42 equals output power / input power and belt slip counts as loss. The nominal ratio is
  only the point's grid coordinate.
* Bounds are ordered by value: the larger equipment-loss curve gives the lower CVT-loss bound.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
from scipy import stats

from benchkit.reduce.equipment import InputEquipmentLoss, OutputEquipmentLoss
from benchkit.reduce.grouping import group_codes, group_rows, median

POINT_KEYS = ["set_ratio", "set_input_speed_rpm", "set_input_torque_nm"]
#: coverage factor of the expanded uncertainty (about 95 % for a normal distribution)
COVERAGE_K = 2.0


def point_id(ratio: float, speed_rpm: float, torque_nm: float) -> str:
    """Stable id of a test point, e.g. ``r0.700_n2000_t120``."""
    return f"r{ratio:.3f}_n{speed_rpm:.0f}_t{torque_nm:03.0f}"


def cvt_run_losses(runs: pd.DataFrame, i0: float, inp: InputEquipmentLoss, out: OutputEquipmentLoss) -> pd.DataFrame:
    """Add Eq. 39-42 columns to used ``cvt`` runs (window means in ``runs``)."""
    n_in, n_out = runs["input_speed_rpm"].to_numpy(), runs["output_speed_rpm"].to_numpy()
    ratio = n_in / (n_out * i0)  # measured ratio, docs/paper-readings.md (Eq. 42)
    t_inc_loss = inp(n_in)
    t_h_in = runs["input_torque_nm"].to_numpy() - t_inc_loss  # Eq. 40
    eq_speed = n_out if out.speed == "output" else n_in
    low, central, high = out.evaluate(eq_speed)
    t_dc = runs["output_torque_nm"].to_numpy()
    r: dict = {"ratio_measured": ratio, "input_equipment_loss_nm": t_inc_loss}
    r["output_equipment_loss_low_nm"], r["output_equipment_loss_nm"], r["output_equipment_loss_high_nm"] = (
        low,
        central,
        high,
    )
    r["cvt_input_torque_nm"] = t_h_in
    r["cvt_output_torque_nm"] = t_dc + central  # Eq. 39/42: T_dc + T_dc,loss (not Eq. 41's minus)
    gear = ratio * i0
    r["torque_loss_nm"] = t_h_in - (t_dc + central) / gear  # Eq. 39
    r["torque_loss_lower_nm"] = t_h_in - (t_dc + high) / gear  # Eq. 39, larger equipment loss
    r["torque_loss_upper_nm"] = t_h_in - (t_dc + low) / gear  # Eq. 39, smaller equipment loss
    r["efficiency"] = (t_dc + central) / (t_h_in * gear)  # Eq. 42
    r["efficiency_lower"] = (t_dc + low) / (t_h_in * gear)  # Eq. 42
    r["efficiency_upper"] = (t_dc + high) / (t_h_in * gear)  # Eq. 42
    # standard uncertainty of the central curve, referred to the input through Eq. 39 (NaN: the
    # campaign did not measure its equipment, only the bounds are known)
    r["output_equipment_u_input_nm"] = out.central_standard_uncertainty(eq_speed) / gear
    r["input_equipment_extrapolated"] = inp.extrapolated(n_in) if inp.source == "runs" else False
    if out.measured_speed_range_rpm is not None:
        lo, hi = out.measured_speed_range_rpm
        span = 0.01 * (hi - lo)
        r["output_equipment_extrapolated"] = (eq_speed < lo - span) | (eq_speed > hi + span)
    else:
        r["output_equipment_extrapolated"] = False
    if runs.columns.intersection(list(r)).empty:
        # the new columns made a table once and joined (a column added to a table one by one costs more)
        return pd.concat([runs, pd.DataFrame(r, index=runs.index)], axis=1)
    return runs.assign(**r)  # columns of these names replaced where they stand


def sensor_uncertainty(sensors: dict, cvt_input_torque_nm, gear_ratio, efficiency):
    """Standard uncertainty from the torque sensors' accuracy classes (rectangular limits).

    Per sensor, as its ``accuracy_of`` states (``SensorSpec``; ``docs/reduction.md`` §5):

    * ``full_scale`` (the default, the data-sheet convention): an error of at most class x full
      scale at any reading, independent between readings: L = T_inc - T_inc,loss -
      (T_dc + T_dc,loss) / (i i0) gives dL/dT_inc = 1, dL/dT_dc = -1 / (i i0), and
      eta = (T_dc + ...) / (T_H,in i i0) gives d eta/dT_inc = -eta / T_H,in,
      d eta/dT_dc = 1 / (T_H,in i i0);
    * ``reading``: a calibrated gain error ``g`` of the reading, ``|g| <= class / 100``, the zero
      tared before every run. The equipment runs are read by the same sensors, so the gain scales
      T_H,in = T_inc - T_inc,loss and T_dc + T_dc,loss alike: the loss (Eq. 39) is off by
      T_H,in (g_in - eta g_out) and the efficiency (Eq. 42) by eta (g_out - g_in).

    Returns (u_loss [N·m], u_efficiency [-]). A missing sensor contributes nothing.
    """
    t_in = np.abs(np.asarray(cvt_input_torque_nm, float))
    eta = np.asarray(efficiency, float)
    gear = np.asarray(gear_ratio, float)
    loss_sq, eff_sq = np.zeros_like(t_in), np.zeros_like(t_in)
    for name, side in (("input_torque_nm", "in"), ("output_torque_nm", "out")):
        s = sensors.get(name)
        if s is None:
            continue
        limit = s.accuracy_class_pct / 100.0 / np.sqrt(3.0)  # rectangular: half-width / sqrt 3
        if s.accuracy_of == "reading":
            loss_sq = loss_sq + (t_in * limit * (1.0 if side == "in" else eta)) ** 2
            eff_sq = eff_sq + (eta * limit) ** 2
        else:
            u = s.full_scale * limit
            loss_sq = loss_sq + (u if side == "in" else u / gear) ** 2
            eff_sq = eff_sq + ((eta * u / t_in) if side == "in" else u / (t_in * gear)) ** 2
    return np.sqrt(loss_sq), np.sqrt(eff_sq)


def _t95(n: np.ndarray) -> np.ndarray:
    return np.where(n > 1, stats.t.ppf(0.975, np.maximum(n - 1, 1)), np.nan)


def outlier_bounds(cvt: pd.DataFrame, k: float) -> tuple[pd.Series, pd.Series]:
    """Per run: its point's median loss and how far from it a repeat may lie [N·m]: ``k`` pooled
    standard deviations, at least 0.02 N·m; infinite where a point has fewer than 3 repeats (no
    outlier can be told). The pooled deviation is the median per-point standard deviation of the
    same nominal ratio (a median, so one outlier cannot inflate it much), or of the same ratio and
    set speed where that is larger and the speed has 3 points or more: the repeat scatter grows with
    speed (the spin loss moves with each run's oil temperature)."""
    loss = cvt["torque_loss_nm"].to_numpy(float)
    ratio, speed, torque = (cvt[c].to_numpy(float) for c in POINT_KEYS)
    points = group_rows(ratio, speed, torque)
    code = group_codes(points, len(loss))
    sd = pd.Series(loss[code >= 0]).groupby(code[code >= 0]).std().to_numpy(float)  # pandas' std, per point
    med, size = np.full(len(loss), np.nan), np.zeros(len(loss))
    for rows in points:
        med[rows], size[rows] = _median(loss[rows]), len(rows)
    first = np.array([rows[0] for rows in points], dtype=int)
    speed_sd, speed_n, ratio_sd = np.full(len(loss), np.nan), np.zeros(len(loss)), np.full(len(loss), np.nan)
    for sweep in group_rows(ratio[first], speed[first]):
        runs = np.concatenate([points[i] for i in sweep])
        speed_sd[runs], speed_n[runs] = _median(sd[sweep]), np.count_nonzero(~np.isnan(sd[sweep]))
    for same in group_rows(ratio[first]):
        ratio_sd[np.concatenate([points[i] for i in same])] = _median(sd[same])
    pooled = np.where(speed_n >= 3, np.fmax(speed_sd, ratio_sd), ratio_sd)
    floor = 0.02  # [N·m] below this a deviation is not worth a flag whatever the noise
    limit = np.where(size >= 3, np.maximum(k * pooled, floor), np.inf)
    return pd.Series(med, index=cvt.index, name="torque_loss_nm"), pd.Series(limit, index=cvt.index)


def _median(v: np.ndarray) -> float:
    """The median of the non-NaN values of ``v`` (NaN where there are none), as pandas takes it."""
    return median(v[~np.isnan(v)])


def flag_outliers(cvt: pd.DataFrame, k: float) -> pd.Series:
    """Flag a repeat whose loss lies further than :func:`outlier_bounds` from its point's median."""
    med, limit = outlier_bounds(cvt, k)
    return (cvt["torque_loss_nm"] - med).abs() > limit


def _pooled_std(points: dict, s: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Pooled standard deviation of one repeat, per (nominal ratio, set input speed) (GUM 4.2.4).

    The repeat scatter comes from the output equipment's run-to-run fluctuation and sensor noise,
    which depend on the shaft speeds, not on the set torque: pooling the torques of a ratio and
    speed gives sum (n_j - 1) over them degrees of freedom (20 for 10 torques x 3 repeats) where a
    point's own s has n - 1 = 2, with which k = 2 would cover about 82 %, not 95 %.
    """
    dof = np.where((n > 1) & np.isfinite(s), n - 1.0, 0.0)
    sweep = group_codes(group_rows(points["set_ratio"], points["set_input_speed_rpm"]), len(dof))
    frame = pd.DataFrame({"ss": dof * np.nan_to_num(s) ** 2, "dof": dof}, index=sweep)
    sums = frame[sweep >= 0].groupby(level=0).sum()  # pandas' sums, per (ratio, speed)
    ss, d = (np.append(sums[c].to_numpy(float), np.nan)[sweep] for c in ("ss", "dof"))  # -1: NaN
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(d > 0, ss / d, np.nan))


_MEAN_COLUMNS = (
    "ratio_measured",
    "input_speed_rpm",
    "output_speed_rpm",
    "input_torque_nm",
    "output_torque_nm",
    "oil_temp_c",
    "input_equipment_loss_nm",
    "output_equipment_loss_nm",
    "output_equipment_loss_low_nm",
    "output_equipment_loss_high_nm",
    "cvt_input_torque_nm",
    "cvt_output_torque_nm",
    "torque_loss_nm",
    "torque_loss_lower_nm",
    "torque_loss_upper_nm",
    "efficiency",
    "efficiency_lower",
    "efficiency_upper",
)


def point_table(
    cvt: pd.DataFrame, campaign: str, expected_repeats: int, inp: InputEquipmentLoss, sensors: dict, i0: float
) -> pd.DataFrame:
    """Statistics of the repeats per point, uncertainty parts, and point flags."""
    keys = [cvt[k].to_numpy(float) for k in POINT_KEYS]
    points = group_rows(*keys)  # the points in groupby(POINT_KEYS)'s order
    point = group_codes(points, len(cvt))
    runs = point >= 0
    columns = (*_MEAN_COLUMNS, "output_equipment_u_input_nm", "oil_temp_min_c", "oil_temp_max_c")
    values = {c: cvt[c].to_numpy()[runs] for c in columns}
    g = pd.DataFrame(values, index=point[runs]).groupby(level=0)  # pandas' sums, by each run's point
    mean, std = g.mean(), g[["ratio_measured", "torque_loss_nm", "efficiency"]].std()
    n = np.bincount(point[runs], minlength=len(points))
    first = np.array([rows[0] for rows in points], dtype=int)
    # the columns gathered first and made a table once (a column added to a table one by one costs more)
    p: dict = {"campaign": campaign, "point_id": [point_id(*k) for k in zip(*(k[first].tolist() for k in keys))]}
    p.update({k: v[first] for k, v in zip(POINT_KEYS, keys)})
    p["n_repeats"] = n
    p["n_repeats_expected"] = expected_repeats
    means = dict(zip(mean.columns, mean.to_numpy().T))  # one float block: its columns, taken at once
    stds = dict(zip(std.columns, std.to_numpy().T))
    for c in _MEAN_COLUMNS:
        p[c] = means[c]
    p["ratio_measured_std"] = stds["ratio_measured"]
    p["oil_temp_min_c"] = g["oil_temp_min_c"].min().to_numpy()
    p["oil_temp_max_c"] = g["oil_temp_max_c"].max().to_numpy()
    half = _t95(n) / np.sqrt(n)
    for name, unit in (("torque_loss", "_nm"), ("efficiency", "")):
        s = stds[name + unit]
        p[f"{name}_std{unit}"] = s
        p[f"{name}_ci95_low{unit}"] = p[name + unit] - half * s
        p[f"{name}_ci95_high{unit}"] = p[name + unit] + half * s
    _budget(p, stds["torque_loss_nm"], means["output_equipment_u_input_nm"], inp, sensors, i0)
    p["flags"] = _point_flags(p, cvt, point, expected_repeats, inp, sensors)
    return pd.DataFrame(p, index=pd.RangeIndex(len(n)))


def _budget(p: dict, s_loss: np.ndarray, u_eq_fit: np.ndarray, inp, sensors: dict, i0: float) -> None:
    """The uncertainty parts and their combination (``docs/reduction.md`` §5), added to the point
    columns ``p`` (name -> array) in place."""
    n = p["n_repeats"]
    u_rep = np.where(n > 1, _pooled_std(p, s_loss, n) / np.sqrt(n), np.nan)
    # output equipment: measured by the campaign, its loss is the central curve, uncertain by that
    # curve's fit (shared by the repeats, so not divided by sqrt n); a run's own fluctuation about
    # it is in the repeat scatter already. Not measured: anywhere between the bounds (rectangular).
    u_eq_bounds = (p["torque_loss_upper_nm"] - p["torque_loss_lower_nm"]) / (2 * np.sqrt(3.0))
    u_eq = np.where(np.isfinite(u_eq_fit), u_eq_fit, u_eq_bounds)
    u_in = inp.standard_uncertainty(p["input_speed_rpm"])
    t_in = p["cvt_input_torque_nm"]
    eff = p["efficiency"]
    u_sens, u_eff_sens = sensor_uncertainty(sensors, t_in, p["ratio_measured"] * i0, eff)
    # the bounds cover the equipment loss; the mean itself is uncertain by its repeatability, the
    # input-equipment loss it used and the sensors' calibration, so the u95 bounds add those (k = 2)
    # outside each bound
    u_stat = COVERAGE_K * np.sqrt(np.nan_to_num(u_rep) ** 2 + u_in**2 + u_sens**2)
    p["torque_loss_lower_u95_nm"] = p["torque_loss_lower_nm"] - u_stat
    p["torque_loss_upper_u95_nm"] = p["torque_loss_upper_nm"] + u_stat
    p["efficiency_lower_u95"] = 1.0 - p["torque_loss_upper_u95_nm"] / t_in  # Eq. 42, right-hand form
    p["efficiency_upper_u95"] = 1.0 - p["torque_loss_lower_u95_nm"] / t_in
    p["torque_loss_u_repeat_nm"] = u_rep
    p["torque_loss_u_equipment_nm"] = u_eq
    p["torque_loss_u_input_equipment_nm"] = u_in
    p["torque_loss_u_sensor_nm"] = u_sens
    u_c = np.sqrt(np.nan_to_num(u_rep) ** 2 + u_eq**2 + u_in**2 + u_sens**2)
    p["torque_loss_u_combined_nm"] = u_c
    p["torque_loss_u95_nm"] = COVERAGE_K * u_c
    # the repeat scatter is one of torque (N·m, pooled above), so the efficiency's is that over
    # T_H,in (Eq. 42: eta = 1 - L / T_H,in); pooling the efficiency's own s over the torques would
    # mix a scatter that grows tenfold from 200 to 20 N·m
    u_eff_rep = u_rep / t_in
    u_eff_eq = np.where(
        np.isfinite(u_eq_fit),
        u_eq / t_in,  # Eq. 42: eta = 1 - L / T_H,in
        (p["efficiency_upper"] - p["efficiency_lower"]) / (2 * np.sqrt(3.0)),
    )
    u_eff_c = np.sqrt(np.nan_to_num(u_eff_rep) ** 2 + u_eff_eq**2 + (eff * u_in / t_in) ** 2 + u_eff_sens**2)
    p["efficiency_u_combined"] = u_eff_c
    p["efficiency_u95"] = COVERAGE_K * u_eff_c


def _point_flags(p: dict, cvt: pd.DataFrame, point: np.ndarray, expected_repeats: int, inp, sensors: dict) -> list[str]:
    """The comma-separated flags of each point (``benchkit.reduce.schema.POINT_FLAGS``) of the point
    columns ``p`` (name -> array); ``point``: each of the runs ``cvt``'s point (-1 for none)."""
    n = p["n_repeats"]
    counted = point >= 0

    def anyof_runs(hit: np.ndarray) -> np.ndarray:  # per point: whether any of its runs is ``hit``
        return np.bincount(point[counted & hit], minlength=len(n)) > 0

    run_flags = [f.split(",") for f in cvt["flags"].tolist()]
    of_runs = {
        x: anyof_runs(np.array([x in f for f in run_flags], dtype=bool)) for x in ("oil_out_of_tolerance", "transient")
    }
    anyof = {
        c: anyof_runs(cvt[c].to_numpy(bool)) for c in ("input_equipment_extrapolated", "output_equipment_extrapolated")
    }
    # a mean reading beyond the sensor's full scale: outside the range its accuracy class is
    # stated for (the plausibility check refuses only beyond SENSOR_OVERLOAD_FACTOR times it)
    above = {
        ch: np.abs(np.asarray(p[ch], dtype=float)) > sensors[ch].full_scale
        for ch in ("input_torque_nm", "output_torque_nm")
        if ch in sensors
    }
    interpolated = (inp.source == "runs") & ~inp.covers(np.asarray(p["set_input_speed_rpm"], dtype=float))
    interpolated &= ~anyof["input_equipment_extrapolated"]
    exceeds = np.asarray(p["efficiency"], dtype=float) <= 0.0  # loss >= T_H,in: the output machine drives (Eq. 43)
    hits = {"missing_repeat": n < expected_repeats, "single_repeat": n == 1, **of_runs, **anyof}
    hits["input_equipment_interpolated"] = interpolated
    hits.update({ch.removesuffix("_nm") + "_above_full_scale": hit for ch, hit in above.items()})
    hits["loss_exceeds_input"] = exceeds
    names = list(hits)
    return [
        ",".join(itertools.compress(names, row))
        for row in zip(*(np.broadcast_to(h, len(n)).tolist() for h in hits.values()))
    ]
