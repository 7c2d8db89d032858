"""Forecast runs: the time loop (``benchkit.sim.kernel``) on one driveline and cycle, and its
result type with the energy audit and the trace deviation.

The model itself (driver, throttle, ratio schedule by throttle opening (Eq. 46), converter,
CVT loss map, vehicle, fuel) is described in ``benchkit.sim.kernel``; it exists once, compiled
by numba or run as plain Python (``implementation="python"``, the same source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from benchkit.sim.cycles import Cycle
from benchkit.sim.engine import GASOLINE_LHV_J_PER_G
from benchkit.sim.kernel_inputs import ENERGY_SINKS, OUT, S_FUEL_CUM_L, S_SPEED_KMH, S_TIME, SERIES
from benchkit.sim.model import Driveline

__all__ = [
    "AUDIT",
    "IMPLEMENTATIONS",
    "MAX_DT_S",
    "SERIES",
    "SimResult",
    "audit_from_kernel",
    "audit_residual",
    "reference_arrays",
    "simulate",
    "tolerance_band",
    "trace_from_kernel",
]

#: largest stable time step [s] (at 1 s the idle controller overshoots; seen on UDDS at 518 s)
MAX_DT_S = 0.1
#: the energy audit of a forecast [J]: the fuel's energy, the engine's work and where it went
AUDIT = ("fuel_energy_j", "engine_work_j", *ENERGY_SINKS)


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
        return {
            "condition": self.condition,
            "mode": self.mode,
            "l_per_100km": self.l_per_100km,
            "fuel_l": self.fuel_l,
            "distance_km": self.distance_km,
            "phases_l_per_100km": self.phases,
            "trace": self.trace,
            "energy_audit_j": self.audit,
            "audit_residual": self.audit_residual,
        }


def audit_residual(a: dict) -> float:
    """Engine work minus where it went (``ENERGY_SINKS``), as a share of the positive engine work [-]."""
    out = sum(a[k] for k in ENERGY_SINKS)
    return (a["engine_work_j"] - out) / max(a["engine_work_positive_j"], 1.0)


def reference_arrays(cycle: Cycle, look_ahead_s: float, dt_s: float):
    """The cycle on the time grid: time [s], target speed now and ``look_ahead_s`` ahead [m/s],
    target acceleration [m/s²] and grade [-], one value per step."""
    n = int(round(cycle.duration_s / dt_s)) + 1
    t_axis = np.arange(n) * dt_s
    v_ref = np.interp(t_axis, cycle.time_s, cycle.speed_kmh) / 3.6
    v_ahead = np.interp(t_axis + look_ahead_s, cycle.time_s, cycle.speed_kmh) / 3.6
    assert cycle.grade is not None, "Cycle.__post_init__ replaces a grade of None by zeros"
    return t_axis, v_ref, v_ahead, np.gradient(v_ref, dt_s), np.interp(t_axis, cycle.time_s, cycle.grade)


def tolerance_band(v_ref_kmh: np.ndarray, dt: float, tol_kmh: float = 2.0, tol_s: float = 1.0):
    """NEDC-style band (lo, hi) [km/h]: within ``tol_kmh`` of the trace at some time within ``tol_s``."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    k = max(1, int(round(tol_s / dt)))
    v = np.asarray(v_ref_kmh, dtype=float)  # edge-padded running min / max over 2k + 1 samples
    return (
        minimum_filter1d(v, 2 * k + 1, mode="nearest") - tol_kmh,
        maximum_filter1d(v, 2 * k + 1, mode="nearest") + tol_kmh,
    )


#: how :func:`simulate` runs the kernel: compiled by numba, or the same source as plain Python
IMPLEMENTATIONS = ("compiled", "python")
#: the series' column labels, made once (pandas builds an index of strings in a fifth of a millisecond)
_SERIES_COLUMNS = pd.Index(SERIES)


def simulate(
    model: Driveline, cycle: Cycle, mode: str = "driver", dt_s: float = 0.1, *, implementation: str = "compiled"
) -> SimResult:
    """Run ``cycle`` with ``model`` (see ``benchkit.sim.kernel`` for the model).

    Parameters
    ----------
    model : Driveline
        The driveline; its CVT loss must be a map lookup (``benchkit.maps.MapLookup``) or
        wrapped with ``benchkit.sim.compiled.tabulate_loss``
    cycle : Cycle
        The drive cycle (``benchkit.sim.cycles.get_cycle``)
    mode : str, optional
        Driver mode, ``driver`` or ``cruise`` (``benchkit.sim.driver``)
    dt_s : float, optional
        Time step [s], 0 < dt_s <= :data:`MAX_DT_S`: the idle-speed controller (0.3 s) and
        the converter's engine-speed dynamics are integrated per step and go unstable at coarser steps
    implementation : str, optional
        ``compiled`` (numba) or ``python`` (the same kernel source as plain Python,
        which a debugger can step through)
    """
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {', '.join(IMPLEMENTATIONS)}, not {implementation!r}")
    if not 0.0 < dt_s <= MAX_DT_S:
        raise ValueError(f"time step dt_s = {dt_s:g} s: benchkit's forward model needs 0 < dt_s <= {MAX_DT_S:g} s")
    from benchkit.sim import compiled

    out, rec, n_steps = compiled.run_compiled(model, cycle, mode, dt_s, record=True, implementation=implementation)
    # the frame holds the kernel's new array as it is (copying it took a fifth of a UDDS run)
    series = pd.DataFrame(rec, columns=_SERIES_COLUMNS, copy=False)
    return _result(cycle, mode, rec, series, audit_from_kernel(out[0]), trace_from_kernel(out[0], dt_s, n_steps))


def audit_from_kernel(o: np.ndarray) -> dict:
    """The energy audit [J] from one row of the kernel's output."""
    a = dict(zip(OUT, (float(x) for x in o)))
    audit = {"fuel_energy_j": a["fuel_g"] * GASOLINE_LHV_J_PER_G}
    audit.update({k: a[k] for k in AUDIT[1:]})
    audit["engine_work_positive_j"] = a["engine_work_positive_j"]
    return audit


def trace_from_kernel(o: np.ndarray, dt_s: float, n_steps: int) -> dict:
    """The trace deviation from one row of the kernel's output: max and RMS |v - v_ref| [km/h], the
    time outside the NEDC-style band (:func:`tolerance_band`) [s]."""
    a = dict(zip(OUT, (float(x) for x in o)))
    return {
        "max_abs_deviation_kmh": a["max_abs_deviation_kmh"],
        "rms_deviation_kmh": math.sqrt(a["sum_sq_deviation_kmh2"] / n_steps),
        "seconds_outside_tolerance": a["steps_outside_tolerance"] * dt_s,
        "within_tolerance": a["steps_outside_tolerance"] == 0,
    }


def _result(cycle: Cycle, mode: str, rec: np.ndarray, series: pd.DataFrame, audit: dict, trace: dict) -> SimResult:
    """The figures of one run from its series ``rec`` (the kernel's array behind ``series``)."""
    t, v, cum = rec[:, S_TIME], rec[:, S_SPEED_KMH], rec[:, S_FUEL_CUM_L]
    fuel_l = float(cum[-1])
    dist_km = float(np.trapezoid(v, t) / 3600.0)
    phases = {}
    for name, (t0, t1) in cycle.phases.items():
        sel = slice(np.searchsorted(t, t0, "left"), np.searchsorted(t, t1, "right"))  # t0 <= t <= t1 (t rises)
        d = float(np.trapezoid(v[sel], t[sel]) / 3600.0)
        c = cum[sel]
        f = float(c[-1] - c[0]) if len(c) else 0.0
        phases[name] = 100.0 * f / d if d > 0 else math.nan
    return SimResult(
        condition=cycle.name,
        mode=mode,
        fuel_l=fuel_l,
        distance_km=dist_km,
        l_per_100km=100.0 * fuel_l / dist_km if dist_km > 0 else math.nan,
        phases=phases,
        trace=trace,
        audit=audit,
        series=series,
    )
