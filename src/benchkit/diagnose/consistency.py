"""A drum log checked against its own engine: logged throttle and engine torque under the
vehicle's throttle map (Eq. 1).

A CAN torque signal is the engine controller's estimate and carries a few N·m of noise; a log
whose torque and throttle disagree by far more than that (a wrong channel, a unit slip, a throttle
map that is not this engine's) cannot be diagnosed as if the model's engine were right, and the
user must see it. The rest of the folder is still diagnosed.
"""

from __future__ import annotations

import numpy as np

from benchkit.io.drum import DrumLog
from benchkit.sim import physics
from benchkit.sim.engine import Engine

#: the disagreement that flags a test: the larger of this [N·m] ...
LIMIT_NM = 10.0
#: ... and this share of the engine's peak torque [-]
LIMIT_SHARE_OF_PEAK = 0.05


def limit_nm(engine: Engine) -> float:
    """The median |logged - Eq. 1| torque above which a test is flagged [N·m]."""
    return max(LIMIT_NM, LIMIT_SHARE_OF_PEAK * max(engine.max_torque_nm))


def throttle_torque_check(log: DrumLog, engine: Engine) -> dict:
    """Median and 90th percentile of |logged torque - T_e(logged throttle, logged speed)| [N·m] over
    the samples with the throttle open (> 0.5 %) and the engine inside its map's speed range."""
    ch = log.channels
    n, a, t = (np.asarray(ch[k], dtype=float) for k in ("engine_speed_rpm", "throttle_pct", "engine_torque_nm"))
    use = (a > 0.5) & (n >= engine.speeds_rpm[0]) & (n <= engine.max_speed_rpm) & np.isfinite(t)
    out: dict = {
        "file": log.file,
        "samples": int(use.sum()),
        "median_abs_nm": float("nan"),
        "p90_abs_nm": float("nan"),
        "limit_nm": limit_nm(engine),
        "flagged": False,
    }
    if use.sum() < 10:
        return out
    ns, al, z = engine.throttle_table()
    model = physics.bilinear_many(ns, al, z, np.ascontiguousarray(n[use]), np.ascontiguousarray(a[use]))  # Eq. 1
    d = np.abs(t[use] - model)
    median, p90 = float(np.median(d)), float(np.percentile(d, 90))
    out.update(median_abs_nm=median, p90_abs_nm=p90, flagged=median > out["limit_nm"])
    return out
