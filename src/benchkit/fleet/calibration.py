"""Per-car calibration from one measured cycle: FTP -> HWFET and HWFET -> FTP, nested.

Most users have measured their car once. ``benchkit fleet --calibrate-on ftp`` (or ``hwfet``)
takes each car's own measured value of that cycle and fits one factor of that car
(:data:`benchkit.sim.calibration.CALIBRATION_PARAMETERS`) on it; the other cycle and the FTP
bags are forecast with it. Everything else is the fleet model (its hot factor, the cold start,
the fleet-wide terms of the calibration specification), fitted on other cars.

With the fleet model's per-car fuels F_i [L] (FTP bags and HWFET) and their derivatives G_i
[L] in the car's factor x (the fuel-map factor: G = F; a physical parameter: the fuel-map factor
k_car of the model times the sensitivity runs' secant, :func:`benchkit.fleet.shape.fuel_slopes`)
the calibrated fuels are F_i + (x - 1) G_i; the measured cycle fixes x in closed form, since
the FTP composite's L/km (EPA's weighting) is linear in the bag fuels (:func:`calibrate_cars`).

Held out (:func:`calibrated_columns`), nested like every fleet figure: a car in outer fold k is
calibrated with the fold's model (fitted on the training cars, with the extensions chosen on
them, and the calibration specification chosen and confirmed on them,
:mod:`benchkit.fleet.calibration_choice`). The 90 % interval of a calibrated forecast comes
from calibrated residuals of the fold's training cars (grouped inner folds: each calibrated on
its own measurement with a model it had no part in, its extensions and specification chosen
again on the inner fold's training cars by the outer fold's rule, :func:`nested_residuals`;
scored on the other cycle; split-conformal bounds), as the uncalibrated intervals do
(:mod:`benchkit.fleet.intervals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from benchkit.fleet.models import FleetModel, fit_model, ftp_l_per_km, prediction_from_fuels
from benchkit.fleet.run import L100KM_MPG
from benchkit.fleet.screen import MEASURED  # the measured column of each figure
from benchkit.stats import conformal_bounds

#: the cycles a car can be calibrated on
CALIBRATION_CYCLES = ("ftp", "hwfet")
#: what each calibration forecasts: the other cycle first (the headline figure), then the bags
TARGETS = {"ftp": ("hwfet", "bag1", "bag2", "bag3"), "hwfet": ("ftp", "bag1", "bag2", "bag3")}
LEVEL = 0.90
INNER_FOLDS = 5


@dataclass(frozen=True)
class CalibrationSpec:
    """How a car is calibrated: the per-car ``parameter`` (``benchkit.sim.calibration``) and the
    fleet-wide ``fleet_terms`` (fleet-model extensions, ``benchkit.fleet.models.EXTENSIONS``)
    added to the fleet model for it."""

    name: str
    parameter: str
    fleet_terms: tuple[str, ...] = ()
    description: str = ""


#: the calibration specifications (registry); the rule of :mod:`benchkit.fleet.calibration_choice`
#: picks one, :data:`DEFAULT_SPEC` (the paper's one scalar) where none other is confirmed
CALIBRATIONS: dict[str, CalibrationSpec] = {
    s.name: s
    for s in (
        CalibrationSpec("fuel_map", "fuel_map", (), "the car's fuel-map factor (the paper's one scalar)"),
        CalibrationSpec("engine_friction", "engine_friction", (), "the car's engine friction factor"),
        CalibrationSpec("road_load", "road_load", (), "the car's road-load factor"),
        CalibrationSpec(
            "fuel_map+generic_friction",
            "fuel_map",
            ("generic_friction",),
            "the car's fuel-map factor, the generic engine's friction one factor for the fleet",
        ),
    )
}
DEFAULT_SPEC = "fuel_map"


def usable_specs(t: pd.DataFrame) -> list[str]:
    """The specifications whose sensitivity runs ``t`` has (the fuel-map factor needs none)."""
    from benchkit.fleet.models import EXTENSIONS
    from benchkit.fleet.shape import has_sensitivity
    from benchkit.sim.calibration import parameter

    def ok(s: CalibrationSpec) -> bool:
        names = [s.parameter] + [EXTENSIONS[e].shape_parameter or "fuel_map" for e in s.fleet_terms]
        return all(parameter(n).linear or has_sensitivity(t, n) for n in names)

    return [n for n, s in CALIBRATIONS.items() if ok(s)]


def _measured_l_per_km(t: pd.DataFrame, cycle: str) -> np.ndarray:
    return L100KM_MPG / (100.0 * t[MEASURED[cycle]].to_numpy(float))


def calibrate_cars(model: FleetModel, t: pd.DataFrame, on: str, parameter: str) -> tuple[dict, np.ndarray]:
    """({figure: forecast [mpg]} of every car of ``t`` calibrated on its own measured ``on``
    (``ftp`` or ``hwfet``) by ``parameter``, the car's factor 1 + x [-]) (module docstring)."""
    from benchkit.fleet.shape import fuel_slopes, shaped
    from benchkit.sim.calibration import FACTOR_RANGE
    from benchkit.sim.calibration import parameter as param

    if on not in CALIBRATION_CYCLES:
        raise ValueError(f"calibrate on {on!r}: one of {', '.join(CALIBRATION_CYCLES)}")
    fuel = model.fuels(t)
    if param(parameter).linear:
        grad = fuel
    else:
        k = model.hot.factor(shaped(t, model.shape))  # the slopes: the sensitivity runs' secant, unshaped
        grad = {key: k * v for key, v in fuel_slopes(t, parameter).items()}
    if on == "ftp":
        m0, g = ftp_l_per_km(t, fuel), ftp_l_per_km(t, grad)
    else:
        km = t["hwfet_km"].to_numpy(float)
        m0, g = fuel["hwfet"] / km, grad["hwfet"] / km
    with np.errstate(divide="ignore", invalid="ignore"):  # a car whose fuel does not move: no factor (NaN)
        x = (_measured_l_per_km(t, on) - m0) / g
    factor = np.where(np.isfinite(x), 1.0 + x, np.nan)
    x = np.where((factor >= FACTOR_RANGE[0]) & (factor <= FACTOR_RANGE[1]), x, np.nan)
    pred = prediction_from_fuels(t, {key: fuel[key] + x * grad[key] for key in fuel})
    return {f: getattr(pred, f) for f in TARGETS[on]}, factor


def residuals(pred: dict, t: pd.DataFrame) -> dict[str, np.ndarray]:
    """log(measured mpg / calibrated forecast mpg) per figure [-] (NaN where not measured)."""
    return {f: np.log(t[MEASURED[f]].to_numpy(float) / v) for f, v in pred.items()}


def _fold_model(tr: pd.DataFrame, exts: tuple[str, ...], spec: CalibrationSpec, estimator: str) -> FleetModel:
    terms = tuple(e for e in spec.fleet_terms if e not in exts)
    return fit_model(tr, tuple(exts) + terms, estimator)


def fold_models(tr: pd.DataFrame, exts, specs, estimator: str) -> dict[str, FleetModel]:
    """The fleet model of each specification fitted on ``tr`` (one fit per distinct set of terms)."""
    fits: dict[tuple[str, ...], FleetModel] = {}
    out = {}
    for name in specs:
        s = CALIBRATIONS[name]
        key = tuple(exts) + tuple(e for e in s.fleet_terms if e not in exts)
        if key not in fits:
            fits[key] = fit_model(tr, key, estimator)
        out[name] = fits[key]
    return out


def _inner_folds(tr: pd.DataFrame) -> np.ndarray:
    from benchkit.fleet.analysis import grouped_folds
    from benchkit.fleet.diagnosis import group_codes

    return grouped_folds(group_codes(tr), INNER_FOLDS, seed=1)


def _put_residuals(out: dict, model: FleetModel, te: pd.DataFrame, sel: np.ndarray, name: str) -> None:
    """The calibrated residuals of the cars ``te`` (rows ``sel``) by specification ``name`` into
    ``out`` ({cycle: {figure: array}})."""
    for on, figs in out.items():
        pred, _ = calibrate_cars(model, te, on, CALIBRATIONS[name].parameter)
        for f, v in residuals(pred, te).items():
            figs[f][sel] = v


def inner_residuals(tr: pd.DataFrame, exts, specs, estimator: str, cycles=CALIBRATION_CYCLES) -> dict:
    """{spec: {cycle: {figure: calibrated residuals}}} of the cars ``tr``, each held out by grouped
    inner folds, every one of ``specs`` with the extensions ``exts``: what the choice of a
    specification scores (:mod:`benchkit.fleet.calibration_choice`)."""
    inner = _inner_folds(tr)
    out = {s: {on: {f: np.full(len(tr), np.nan) for f in TARGETS[on]} for on in cycles} for s in specs}
    for j in np.unique(inner):
        te, sel = tr[inner == j], np.flatnonzero(inner == j)
        models = fold_models(tr[inner != j], exts, specs, estimator)
        for s in specs:
            _put_residuals(out[s], models[s], te, sel, s)
    return out


def nested_residuals(tr: pd.DataFrame, rule, estimator: str, cycles=CALIBRATION_CYCLES) -> dict:
    """{cycle: {figure: calibrated residuals}} of the cars ``tr`` (an outer fold's training cars),
    each held out by grouped inner folds, with the extensions and the specification chosen again
    on each inner fold's training cars by ``rule(train) -> (extensions, specification)``: the rule
    the outer fold was chosen by. A residual's car took no part in choosing what calibrates it, as
    the outer fold's cars took none (reusing the outer fold's choice, made on all of ``tr``, would
    score each inner car with a choice it had a part in: inner residuals slightly optimistic, the
    interval built from them too narrow)."""
    inner = _inner_folds(tr)
    out = {on: {f: np.full(len(tr), np.nan) for f in TARGETS[on]} for on in cycles}
    for j in np.unique(inner):
        fit = tr[inner != j]
        exts, name = rule(fit)
        _put_residuals(
            out, fold_models(fit, exts, (name,), estimator)[name], tr[inner == j], np.flatnonzero(inner == j), name
        )
    return out


def calibrated_columns(
    t: pd.DataFrame,
    folds: np.ndarray,
    exts_by_fold: dict,
    spec_by_fold: dict,
    estimator: str,
    cycles,
    rule,
    intervals: bool = True,
) -> dict[str, np.ndarray]:
    """Held-out calibrated forecasts (module docstring), per calibration cycle ``on``:
    ``calibrated_<on>_<figure>_mpg``, ``_err_pct``, ``_lo90_mpg`` / ``_hi90_mpg`` (with
    ``intervals``: from :func:`nested_residuals` by ``rule``, the rule that chose the fold's
    ``exts_by_fold`` / ``spec_by_fold``) and ``calibrated_<on>_factor``."""
    cols: dict[str, np.ndarray] = {}

    def put(name: str, sel: np.ndarray, v) -> None:
        cols.setdefault(name, np.full(len(t), np.nan))[sel] = v

    for k in np.unique(folds):
        tr, te, sel = t[folds != k], t[folds == k], np.flatnonzero(folds == k)
        exts, name = tuple(exts_by_fold[int(k)]), spec_by_fold[int(k)]
        model = fold_models(tr, exts, (name,), estimator)[name]
        inner = nested_residuals(tr, rule, estimator, cycles) if intervals else {}
        for on in cycles:
            p = f"calibrated_{on}"
            pred, factor = calibrate_cars(model, te, on, CALIBRATIONS[name].parameter)
            put(f"{p}_factor", sel, factor)
            for f, v in pred.items():
                meas = te[MEASURED[f]].to_numpy(float)
                put(f"{p}_{f}_mpg", sel, v)
                put(f"{p}_{f}_err_pct", sel, 100.0 * (v - meas) / meas)
                if on in inner:
                    lo, hi = conformal_bounds(inner[on][f], LEVEL)
                    put(f"{p}_{f}_lo90_mpg", sel, v * np.exp(lo) if np.isfinite(lo) else np.nan)
                    put(f"{p}_{f}_hi90_mpg", sel, v * np.exp(hi) if np.isfinite(hi) else np.nan)
    return cols


def figures(out: pd.DataFrame, prefix: str, on: str) -> dict:
    """Median and 90th percentile of |error| [%], and the 90 % intervals' coverage [%] and
    median half-width [%], of each calibrated figure ``<prefix>_<on>_<figure>``."""
    s: dict = {}
    for f in TARGETS[on]:
        key = f"{prefix}_{on}_{f}"
        e = np.abs(out[f"{key}_err_pct"].to_numpy(float))
        measured = out[MEASURED[f]].notna().to_numpy() if MEASURED[f] in out else np.ones(len(e), bool)
        # measured but not forecast: a factor outside FACTOR_RANGE (a car without that bag is not one)
        refused = int(np.count_nonzero(measured & ~np.isfinite(e)))
        e = e[np.isfinite(e)]
        s[f"{key}_refused_cars"] = refused
        if e.size == 0:
            continue
        s[f"{key}_median_abs_err_pct"] = float(np.median(e))
        s[f"{key}_p90_abs_err_pct"] = float(np.percentile(e, 90))
        s[f"{key}_cars"] = int(e.size)
        if f"{key}_lo90_mpg" in out:
            lo, hi, v = (out[f"{key}_{c}"].to_numpy(float) for c in ("lo90_mpg", "hi90_mpg", "mpg"))
            m = out[MEASURED[f]].to_numpy(float)
            ok = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(m)
            if ok.any():
                s[f"{key}_coverage90_pct"] = 100.0 * float(((m >= lo) & (m <= hi))[ok].mean())
                s[f"{key}_half_width90_median_pct"] = float(np.median(50.0 * (hi - lo)[ok] / v[ok]))
    return s


def model_record(out: pd.DataFrame, spec: str, cycles) -> dict:
    """What a fitted model keeps of its calibration (``analysis.json``'s ``model.calibration``):
    the specification and, per calibration cycle and figure, the split-conformal bounds of the
    held-out calibrated residuals (so that ``--model-from`` gives intervals from that file alone)."""
    rec: dict = {"specification": spec, "level": LEVEL, "residual": "log(measured mpg / calibrated forecast mpg)"}
    for on in cycles:
        rec[on] = {}
        for f in TARGETS[on]:
            e = np.log(out[MEASURED[f]].to_numpy(float) / out[f"calibrated_{on}_{f}_mpg"].to_numpy(float))
            lo, hi = conformal_bounds(e[np.isfinite(e)], LEVEL)
            rec[on][f] = [float(x) if np.isfinite(x) else None for x in (lo, hi)]
    return rec


def read_calibration_record(rec, key: str = "calibration") -> dict | None:
    """A model record's ``calibration`` (:func:`model_record`, with the fleet ``model`` and its
    ``description``) read back and checked; ValueError naming the key at fault (``key``: the
    record's own, e.g. ``model.calibration``) and what was expected. The record as given (bounds
    null where unbounded), or None."""
    from benchkit.fleet.fitted import FleetModel, record_bounds, record_get, record_level, record_object

    if rec is None:
        return None
    rec = record_object(rec, key, "the calibration record (an object: specification, level, model, ftp / hwfet)")
    spec = record_get(rec, "specification", key + ".", f"one of {sorted(CALIBRATIONS)}")
    if not isinstance(spec, str) or spec not in CALIBRATIONS:
        raise ValueError(f"key '{key}.specification': expected one of {sorted(CALIBRATIONS)}, found {spec!r}")
    record_level(rec, key + ".")
    if not isinstance(rec.get("description", ""), str):
        raise ValueError(f"key '{key}.description': expected a text, found {rec['description']!r}")
    FleetModel.from_dict(record_get(rec, "model", key + ".", "the fleet model record"), where=key + ".model.")
    cycles = [on for on in CALIBRATION_CYCLES if on in rec]
    if not cycles:
        raise ValueError(f"key '{key}': expected the bounds of a calibration cycle ({' or '.join(CALIBRATION_CYCLES)})")
    for on in cycles:
        figs = record_object(rec[on], f"{key}.{on}", f"an object of bounds, one per figure of {list(TARGETS[on])}")
        for f in TARGETS[on]:
            record_bounds(record_get(figs, f, f"{key}.{on}.", "[lower, upper] bounds"), f"{key}.{on}.{f}")
    return dict(rec)


__all__ = [
    "CALIBRATIONS",
    "CALIBRATION_CYCLES",
    "DEFAULT_SPEC",
    "TARGETS",
    "CalibrationSpec",
    "calibrate_cars",
    "calibrated_columns",
    "figures",
    "fold_models",
    "inner_residuals",
    "model_record",
    "nested_residuals",
    "read_calibration_record",
    "residuals",
    "usable_specs",
]
