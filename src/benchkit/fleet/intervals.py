"""Per-car 90 % intervals of the fleet models' FTP and HWFET forecasts [mpg], nested.

The interval of a car says where its measurement lies, read off residuals the car had no part
in. The residual of a forecast is e = log(measured mpg / forecast mpg) [-]. For a car held out
in outer fold k of :func:`benchkit.fleet.analysis.analyse`, its bounds come from the training
cars of that fold alone: they are split into grouped inner folds (:data:`INNER_FOLDS`, by test
vehicle), the fold's model (its extensions, refitted with the same estimator) is fitted on the
others and forecasts each inner fold, and the bounds are the split-conformal order statistics of
those inner residuals (:func:`benchkit.stats.conformal_bounds`: no distribution assumed, the
tail of the EPA file's WRX kept). The interval is [forecast exp(lo), forecast exp(hi)].

The fitted model (``analysis.json``'s ``model``) records the bounds of its own held-out
residuals (every scored car, leave one test vehicle out), so that a model used on another
table (``--model-from``) gives its intervals from that file alone.

The summary's intervals of the fleet's median and 90th-percentile errors resample the test
vehicles (:func:`vehicle_bootstrap_interval`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from benchkit.fleet.diagnosis import group_codes
from benchkit.fleet.models import fit_model
from benchkit.stats import conformal_bounds

LEVEL = 0.90
INNER_FOLDS = 5
CYCLES = (("ftp", "ftp_mpg"), ("hwfet", "hwfet_mpg"))


def _inner_residuals(tr: pd.DataFrame, exts: tuple[str, ...], estimator: str) -> dict[str, np.ndarray]:
    """Held-out residuals of the training cars ``tr`` by grouped inner folds.

    The inner folds refit the outer fold's extensions ``exts`` rather than choose them again on
    their own training cars (as the calibrated intervals do, ``benchkit.fleet.calibration.nested_residuals``):
    that choice saw the inner held-out cars, so in principle these residuals are slightly
    optimistic. On the bundled EPA file choosing again changed no figure (measured once: every
    inner fold chooses the cold start, as every outer fold does), at four times the CPU."""
    from benchkit.fleet.analysis import grouped_folds

    inner = grouped_folds(group_codes(tr), INNER_FOLDS, seed=1)
    out = {c: np.full(len(tr), np.nan) for c, _ in CYCLES}
    for j in np.unique(inner):
        te = tr[inner == j]
        pred = fit_model(tr[inner != j], exts, estimator).predict(te)
        for c, col in CYCLES:
            out[c][np.flatnonzero(inner == j)] = np.log(te[col].to_numpy(float) / getattr(pred, c))
    return out


def nested_interval_columns(
    t: pd.DataFrame, folds: np.ndarray, out: pd.DataFrame, prefix: str, exts_by_fold: dict, estimator: str
) -> dict[str, np.ndarray]:
    """``<prefix>_<cycle>_lo90_mpg`` / ``_hi90_mpg`` per car (module docstring); ``out`` holds the
    held-out forecasts ``<prefix>_<cycle>_mpg``; ``exts_by_fold``: fold -> the extensions its model has."""
    cols = {f"{prefix}_{c}_{s}90_mpg": np.full(len(t), np.nan) for c, _ in CYCLES for s in ("lo", "hi")}
    for k in np.unique(folds):
        inner = _inner_residuals(t[folds != k], tuple(exts_by_fold.get(int(k), ())), estimator)
        sel = np.flatnonzero(folds == k)
        for c, _ in CYCLES:
            lo, hi = conformal_bounds(inner[c], LEVEL)
            if not (np.isfinite(lo) and np.isfinite(hi)):  # too few training cars for a 90 % bound: none
                continue
            f = out[f"{prefix}_{c}_mpg"].to_numpy(float)[sel]
            cols[f"{prefix}_{c}_lo90_mpg"][sel] = f * np.exp(lo)
            cols[f"{prefix}_{c}_hi90_mpg"][sel] = f * np.exp(hi)
    return cols


def coverage_summary(out: pd.DataFrame, measured: pd.DataFrame, prefix: str) -> dict:
    """``<prefix>_<cycle>_coverage90_pct``: the share of cars whose measurement lies in its
    interval [%], and the median half-width relative to the forecast [%]."""
    s: dict = {}
    for c, col in CYCLES:
        lo, hi = out.get(f"{prefix}_{c}_lo90_mpg"), out.get(f"{prefix}_{c}_hi90_mpg")
        if lo is None or hi is None:
            continue
        m = measured[col].to_numpy(float)
        lo_, hi_ = lo.to_numpy(float), hi.to_numpy(float)
        ok = np.isfinite(lo_) & np.isfinite(hi_) & np.isfinite(m)
        if not ok.any():  # no interval (a model record without bounds): nothing to count
            continue
        inside = (m >= lo_) & (m <= hi_)
        s[f"{prefix}_{c}_coverage90_pct"] = 100.0 * float(inside[ok].mean())
        f = out[f"{prefix}_{c}_mpg"].to_numpy(float)
        s[f"{prefix}_{c}_half_width90_median_pct"] = float(np.median(50.0 * (hi_ - lo_)[ok] / f[ok]))
    return s


def model_interval(out: pd.DataFrame, measured: pd.DataFrame, prefix: str) -> dict:
    """The record a fitted model keeps: bounds of the held-out residuals of ``prefix``'s forecasts."""
    rec: dict = {"level": LEVEL, "residual": "log(measured mpg / forecast mpg)", "method": "split-conformal"}
    for c, col in CYCLES:
        e = np.log(measured[col].to_numpy(float) / out[f"{prefix}_{c}_mpg"].to_numpy(float))
        lo, hi = conformal_bounds(e, LEVEL)
        rec[c] = [lo, hi]
        rec[f"{c}_cars"] = int(np.isfinite(e).sum())
    return rec


def frozen_interval_columns(out: pd.DataFrame, record: dict | None) -> dict[str, np.ndarray]:
    """``frozen_<cycle>_lo90_mpg`` / ``_hi90_mpg`` from a fitted model's record alone (NaN without
    one, or where its bound was unbounded: fitted on too few cars)."""
    cols = {}
    for c, _ in CYCLES:
        f = out[f"frozen_{c}_mpg"].to_numpy(float)
        lo, hi = (record or {}).get(c, [np.nan, np.nan])
        lo, hi = (x if np.isfinite(x) else np.nan for x in (float(lo), float(hi)))
        cols[f"frozen_{c}_lo90_mpg"] = f * np.exp(float(lo))
        cols[f"frozen_{c}_hi90_mpg"] = f * np.exp(float(hi))
    return cols


def interval_record_json(rec: dict) -> dict:
    """The interval record with an unbounded side (too few residuals) written as None (JSON has no inf)."""
    return {
        k: ([None if not np.isfinite(x) else float(x) for x in v] if k in ("ftp", "hwfet") else v)
        for k, v in rec.items()
    }


def read_interval_record(rec, key: str = "interval") -> dict | None:
    """An interval record read back (``ftp`` / ``hwfet``: two bounds, None for an unbounded side);
    ValueError naming the key at fault (``key``: the record's own) and what was expected."""
    from benchkit.fleet.fitted import record_bounds, record_get, record_level, record_object

    if rec is None:
        return None
    out = dict(record_object(rec, key, "an interval record (an object with level, ftp and hwfet)"))
    out["level"] = record_level(out, key + ".")
    for c, _ in CYCLES:
        out[c] = list(record_bounds(record_get(out, c, key + ".", "[lower, upper] bounds"), f"{key}.{c}"))
    return out


#: resamples of the test vehicles behind the summary's intervals
BOOTSTRAP_DRAWS = 2000


def vehicle_bootstrap_interval(
    abs_err: np.ndarray,
    vehicles: np.ndarray,
    q: tuple[float, ...] = (50.0, 90.0),
    level: float = 0.90,
    draws: int = BOOTSTRAP_DRAWS,
    seed: int = 0,
) -> np.ndarray:
    """Percentile intervals [len(q), 2] of the ``q``-th percentiles of ``abs_err`` [%] when the
    test vehicles (``vehicles``, one id per car) are drawn again with replacement, each with all
    its cars: the sampling spread of the median and 90th percentile of these held-out errors
    over other cars like these. The model is not refitted or chosen again per draw, so the spread
    of what fitting and choosing would do on other cars is not in it (the cost of choosing is
    measured by :mod:`benchkit.fleet.audit`)."""
    ids = pd.Series(vehicles)
    missing = ids.isna() | (ids.astype(str).str.strip() == "")
    if missing.any():
        raise ValueError(f"{int(missing.sum())} car(s) without a test vehicle id: the intervals resample vehicles")
    codes = pd.factorize(ids.astype(str))[0]
    n_groups = int(codes.max()) + 1
    counts = np.random.default_rng(seed).multinomial(n_groups, np.full(n_groups, 1.0 / n_groups), size=draws)
    stat = np.array([np.percentile(np.repeat(abs_err, c[codes]), q) for c in counts])
    lo, hi = 50.0 * (1.0 - level), 50.0 * (1.0 + level)
    return np.percentile(stat, [lo, hi], axis=0).T
