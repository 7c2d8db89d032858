"""Physical plausibility of each run, checked before any average (``docs/reduction.md`` §4a).

A run that fails is excluded, with its reason, and never enters a mean, an equipment curve or a
map cell. The rules, in the order they are applied:

1. every sample's magnitude within its channel's limit (:func:`channel_limits`), checked in the
   worker before the steady window is averaged: torques within the rig's declared range
   (``torque_range_nm`` in ``campaign.json``; else :data:`SENSOR_OVERLOAD_FACTOR` times the
   sensor's full scale; else :data:`DEFAULT_TORQUE_LIMIT_NM`), speeds within
   :data:`MAX_SPEED_RPM`, oil within :data:`OIL_LIMIT_C`: all kinds of run;
2. ``cvt`` runs: the measured ratio within :data:`RATIO_TOLERANCE` of the set ratio;
3. torque loss (Eq. 39) at least 0 within the expanded (k = 2) sensor uncertainty, which is the
   same as efficiency at most 1 within that uncertainty.

A loss *above* the input torque (efficiency below 0) is not refused: where the CVT's spin loss
exceeds the input torque the output machine drives, and the loss is a valid measurement (the
map is indexed by input torque and holds the loss, Eq. 43); the point is flagged
``loss_exceeds_input``. The sign and unit errors a rule "efficiency above 0" used to catch are
caught by the cross-checks: measured against set (:mod:`.setpoints`), each point against the
campaign's loss surface (:mod:`.surface`), the campaign's physics (:mod:`.physics`) and the
outlier-repeat rule.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from benchkit.io.plausible import stated_numbers
from benchkit.reduce.points import COVERAGE_K, sensor_uncertainty

#: allowed relative deviation of the measured ratio n_in / (n_out i0) from the set ratio [-]
#: (belt slip is below 2 % at a steady point; 5 % means a wrong speed channel or set point)
RATIO_TOLERANCE = 0.05
#: a torque reading beyond this multiple of the sensor's full scale is not a measurement: torque
#: flanges are built to about twice their nominal torque (limit torque)
SENSOR_OVERLOAD_FACTOR = 2.0
#: torque magnitude limit where the campaign declares neither a range nor a sensor [N·m]
DEFAULT_TORQUE_LIMIT_NM = 10_000.0
#: largest plausible shaft speed magnitude [r/min]
MAX_SPEED_RPM = 30_000.0
#: largest plausible |oil temperature| [°C] (the campaign's tolerance decides use; this only
#: stops a placeholder such as 1e308 before it is averaged)
OIL_LIMIT_C = 300.0
TORQUE_CHANNELS = ("input_torque_nm", "output_torque_nm")
#: how the reason of rule 3 (a negative loss) starts: the campaign's physics still sees those runs
NEGATIVE_LOSS = "implausible: torque loss"


def channel_limits(meta, source) -> dict[str, float]:
    """Largest plausible |sample| per run-log channel (module rule 1): torques [N·m], speeds
    [r/min], oil [°C]."""
    declared = stated_numbers(
        meta.model_extra,
        "torque_range_nm",
        TORQUE_CHANNELS,
        source,
        '{"input_torque_nm": <max |T| in N·m>, "output_torque_nm": <max |T| in N·m>}',
    )
    out = {}
    for ch in TORQUE_CHANNELS:
        if ch in declared:
            out[ch] = declared[ch]
        elif ch in meta.sensors:
            out[ch] = SENSOR_OVERLOAD_FACTOR * meta.sensors[ch].full_scale
        else:
            out[ch] = DEFAULT_TORQUE_LIMIT_NM
    out["input_speed_rpm"] = out["output_speed_rpm"] = MAX_SPEED_RPM
    out["oil_temp_c"] = OIL_LIMIT_C
    return out


def cvt_problems(cvt: pd.DataFrame, i0: float, sensors: dict) -> pd.Series:
    """Rules 2-3 for ``cvt`` runs with Eq. 39-42 columns: a reason, or "" when plausible."""
    if cvt.empty:
        return pd.Series([], index=cvt.index, dtype=object)
    ratio = cvt["ratio_measured"].to_numpy(dtype=float)
    nominal = cvt["set_ratio"].to_numpy(dtype=float)
    eff = cvt["efficiency"].to_numpy(dtype=float)
    loss = cvt["torque_loss_nm"].to_numpy(dtype=float)
    with np.errstate(all="ignore"):
        u_loss, _ = sensor_uncertainty(sensors, cvt["cvt_input_torque_nm"].to_numpy(dtype=float), ratio * i0, eff)
    u_loss = np.broadcast_to(np.nan_to_num(u_loss, nan=0.0, posinf=0.0), loss.shape)
    reasons = []
    for k in range(len(cvt)):
        r = ""
        if not (math.isfinite(ratio[k]) and math.isfinite(eff[k]) and math.isfinite(loss[k])):
            r = f"implausible: non-finite result (measured ratio {ratio[k]}, efficiency {eff[k]}, loss {loss[k]} N·m)"
        elif abs(ratio[k] / nominal[k] - 1.0) > RATIO_TOLERANCE:
            r = (
                f"implausible: measured ratio {ratio[k]:.4f} is {100 * (ratio[k] / nominal[k] - 1):+.1f} % from the "
                f"set ratio {nominal[k]:g} (allowed ±{100 * RATIO_TOLERANCE:g} %): a speed channel or set point is "
                "wrong"
            )
        elif loss[k] + COVERAGE_K * u_loss[k] < 0.0:
            r = (
                f"implausible: torque loss {loss[k]:.4g} N·m is below 0 (efficiency {eff[k]:.4g} above 1) beyond "
                f"the sensor uncertainty (±{COVERAGE_K * u_loss[k]:.2g} N·m)"
            )
        reasons.append(r)
    return pd.Series(reasons, index=cvt.index, dtype=object)
