"""Fleet results, cross-validated by test vehicle: the baseline, the fleet-level diagnosis, the
extension (models in :mod:`benchkit.fleet.models`).

Nothing is fitted per car. What is fitted on the fleet is only ever fitted on the training cars and judged on
cars left out, grouped by ``test_vehicle_id``: the EPA list has several rows (configurations) of one test
vehicle, which must not sit on both sides of a split. By default each test vehicle is left out in turn (leave-
one-group-out, deterministic); ``k_folds`` >= 2 gives that many grouped folds instead.

The diagnosis tests which attributes explain the baseline's held-out errors: the cold start (bag 1 against bag
3, the same trace hot; a t-test over test vehicles of their mean difference) and every attribute of
:data:`~benchkit.fleet.models.ATTRIBUTES` against the FTP and the HWFET error. By default (``rank``) a Spearman
rank test over test vehicles of their mean error against their attribute value: one observation per vehicle (its
configurations are not independent evidence) and ranks (the errors are heavy-tailed: a generic car misses a few
cars, the EPA file's WRX, by 35..50 %, which would dominate a least-squares test, as they would the fuel factor,
fitted robustly for the same reason). ``ols_clustered``: OLS over cars, standard errors clustered by vehicle,
Student's t on (vehicles - 1) degrees of freedom. Either way the effect is a slope in points of error per SD of
the attribute. p-values are Holm-corrected over the tests that could be made (an attribute carried by too few
vehicles is reported, not tested). The cause named is the significant one (adjusted p < :data:`ALPHA`) with the
largest effect, the cold start's in points of bag-1 error, an attribute's in points of FTP or HWFET error per
standard deviation of the attribute; the extended model applies the cold-start extension where that is
significant and the one significant attribute with the largest effect (one only: the attributes are correlated,
N/V ratio with axle ratio for one). With the default specification (``confirm``) only the extensions that the
confirmation split confirms enter it: chosen so on half A of the test vehicles, confirmed on half B
(:mod:`benchkit.fleet.confirmation`). Where that leaves nothing, there is no extended model to report.

The extended model's held-out errors are honest about that choice too: in every fold the choice (the diagnosis
and, with ``confirm``, the confirmation on the halves of the training cars) is made again on the training cars
alone (inner grouped 5-fold cross-validations) and the extensions it chooses there are the ones fitted and
judged (nested cross-validation).

How the diagnosis tests and fits is a :class:`Specification` (attribute test, alpha, fuel-factor estimator);
what choosing one on the same table costs is measured by :mod:`benchkit.fleet.audit`. The summary's figures come
with 90 % intervals from resampling the test vehicles (:func:`vehicle_bootstrap_interval`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from benchkit.fleet.calibrated import analyse_calibration, score_frozen_calibrated
from benchkit.fleet.diagnosis import (
    ALPHA,
    ATTRIBUTE_TESTS,
    MIN_GROUPS,
    MIN_VARYING_GROUPS,
    _varying_groups,
    choose_extensions,
    diagnose_fleet,
    group_codes,
    vehicle_means,
)
from benchkit.fleet.domain import (  # noqa: F401 - re-exported
    HYBRID_BAG2_OVER_BAG3,
    HYBRID_HWFET_OVER_FTP,
    _scorable,
    domain_records,
    implausible_for_a_conventional_car,
)
from benchkit.fleet.domain import OUTSIDE_DOMAIN_COLUMN as _OD
from benchkit.fleet.intervals import (
    LEVEL,
    coverage_summary,
    frozen_interval_columns,
    model_interval,
    nested_interval_columns,
    vehicle_bootstrap_interval,
)
from benchkit.fleet.models import (
    COLD_START_MODELS,
    EXTENSIONS,
    FUEL_ESTIMATORS,
    FleetModel,
    Prediction,
    fit_model,
)
from benchkit.stats import holm

INNER_FOLDS = 5
_MEASURED = (
    ("bag1", "ftp_bag1_mpg"),
    ("bag2", "ftp_bag2_mpg"),
    ("bag3", "ftp_bag3_mpg"),
    ("ftp", "ftp_mpg"),
    ("hwfet", "hwfet_mpg"),
    ("urban", "hot_udds_mpg"),
)


@dataclass
class FleetAnalysis:
    """The fleet analysis of :func:`analyse`: the per-car table, the cause tests and the summary.

    Attributes
    ----------
    table : pandas.DataFrame
        Per car: the measured fuel economy and the baseline and extended forecasts (held out), with
        their errors.
    tests : list of dict
        The cause tests on the fleet's residuals.
    cause : str
        The named cause (``none``: none named).
    extension : str
        The chosen model's description (empty: the baseline).
    extensions : tuple of str
        The names of the extensions the final model carries (``benchkit.fleet.models.EXTENSIONS``).
    summary : dict
        The summary record (``analysis.json``): errors with their intervals, the chosen model, the
        cars left out.
    """

    table: pd.DataFrame
    tests: list[dict] = field(default_factory=list)
    cause: str = "none"
    extension: str = ""
    extensions: tuple[str, ...] = ()
    summary: dict = field(default_factory=dict)


def _abs_error_summary(out: pd.DataFrame, prefix: str, intervals: bool = True) -> dict:
    """Median and 90th percentile of the |error| columns ``<prefix>_<cycle>_err_pct`` that have
    values, each with its 90 % interval over test vehicles (``..._ci90``) if ``intervals``."""
    summary: dict[str, float | list[float]] = {}
    for cyc in ("ftp", "hwfet", "bag1"):
        col = f"{prefix}_{cyc}_err_pct"
        if col in out and out[col].notna().any():
            has = out[col].notna()
            e = np.abs(out.loc[has, col].to_numpy(float))
            summary[f"{prefix}_{cyc}_median_abs_err_pct"] = float(np.median(e))
            summary[f"{prefix}_{cyc}_p90_abs_err_pct"] = float(np.percentile(e, 90))
            if intervals:
                ci = vehicle_bootstrap_interval(e, out.loc[has, "test_vehicle_id"].to_numpy())
                summary[f"{prefix}_{cyc}_median_abs_err_pct_ci90"] = [float(v) for v in ci[0]]
                summary[f"{prefix}_{cyc}_p90_abs_err_pct_ci90"] = [float(v) for v in ci[1]]
    return summary


def grouped_folds(groups: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """Fold per car; a group never spans two folds. ``k`` = 0 (or >= groups): one fold per group."""
    n_groups = int(groups.max()) + 1
    if k == 0 or k >= n_groups:
        return groups.copy()
    perm = np.random.default_rng(seed).permutation(n_groups)
    return perm[groups] % k


def _errors(pred: Prediction, t: pd.DataFrame, prefix: str) -> dict:
    from benchkit.fleet.attributes import hot_udds_mpg

    out = {}
    for name, col in _MEASURED:
        f = getattr(pred, name)
        meas = (t[col] if col in t else hot_udds_mpg(t)).to_numpy(float)  # hot UDDS: derived if not yet
        out[f"{prefix}_{name}_mpg"] = f
        out[f"{prefix}_{name}_err_pct"] = 100.0 * (f - meas) / meas
    return out


def cross_validate(t: pd.DataFrame, folds: np.ndarray, choose, estimator: str = "huber") -> tuple[dict, list[dict]]:
    """Held-out errors of the model ``choose(train) -> extensions`` fitted per fold (the hot
    factor by ``estimator``)."""
    cols: dict[str, np.ndarray] = {}
    params = []
    for k in np.unique(folds):
        tr, te = t[folds != k], t[folds == k]
        exts = choose(tr)
        model = fit_model(tr, exts, estimator)
        params.append({"fold": int(k), "extensions": list(exts), **model.params})
        for name, v in _errors(model.predict(te), te, "x").items():
            cols.setdefault(name, np.full(len(t), np.nan))[np.flatnonzero(folds == k)] = v
    return cols, params


@dataclass(frozen=True)
class Specification:
    """How the fleet analysis chooses and fits: the attribute test (:data:`ATTRIBUTE_TESTS`),
    its Holm-adjusted significance level, the fuel-factor estimator
    (:data:`~benchkit.fleet.models.FUEL_ESTIMATORS`), the cold-start model (one of
    :data:`~benchkit.fleet.models.COLD_START_MODELS`), and whether an extension must be
    confirmed on the half of the test vehicles it was not chosen on
    (:mod:`benchkit.fleet.confirmation`) before a model uses it. The default is benchkit's,
    fixed before any other file was seen (README, fleet section)."""

    attribute_test: str = "rank"
    alpha: float = ALPHA
    fuel_estimator: str = "huber"
    cold_start: str = "cold_start"
    confirm: bool = True

    def __post_init__(self):
        if self.attribute_test not in ATTRIBUTE_TESTS:
            raise ValueError(f"attribute test {self.attribute_test!r}: one of {sorted(ATTRIBUTE_TESTS)}")
        if self.fuel_estimator not in FUEL_ESTIMATORS:
            raise ValueError(f"fuel-factor estimator {self.fuel_estimator!r}: one of {sorted(FUEL_ESTIMATORS)}")
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"alpha = {self.alpha}: a significance level in (0, 1)")
        if self.cold_start not in COLD_START_MODELS:
            raise ValueError(f"cold-start model {self.cold_start!r}: one of {sorted(COLD_START_MODELS)}")


def _chosen_on(tr: pd.DataFrame, spec: Specification = Specification()) -> tuple[str, ...]:
    """The diagnosis run on ``tr`` alone (inner grouped folds): the extensions it chooses, and
    with ``spec.confirm`` of those chosen on ``tr``'s half A the ones half B confirms
    (:mod:`benchkit.fleet.confirmation`): what the whole analysis would put in its default model
    had it seen ``tr`` only."""
    if spec.confirm:
        from benchkit.fleet.confirmation import confirmation

        return tuple(confirmation(tr, spec, INNER_FOLDS, seed=1, reverse=False)["extensions"])
    inner = grouped_folds(group_codes(tr), INNER_FOLDS, seed=1)
    base, _ = cross_validate(tr, inner, lambda _: (), spec.fuel_estimator)
    return choose_extensions(diagnose_fleet(tr, base, spec.attribute_test, spec.alpha), spec.cold_start)


def _car_intervals(t, folds, out: pd.DataFrame, ext_params: list[dict], exts, spec: Specification) -> dict:
    """Per-car 90 % intervals of the baseline and extended forecasts, added to ``out`` as columns
    (:mod:`benchkit.fleet.intervals`, nested in the folds); returns their coverage summary."""
    models = {"baseline": {}, "extended": {int(p["fold"]): tuple(p["extensions"]) for p in ext_params}}
    summary: dict = {"interval_level": LEVEL}
    for prefix, by_fold in models.items():
        if prefix == "extended" and not exts:
            continue
        for name, v in nested_interval_columns(t, folds, out, prefix, by_fold, spec.fuel_estimator).items():
            out[name] = v
        summary |= coverage_summary(out, t, prefix)
    return summary


def _folds(t: pd.DataFrame, k_folds: int, seed: int) -> tuple[np.ndarray, int]:
    """(the grouped folds of the scored cars, the number of test vehicles); ValueError for too few."""
    groups = group_codes(t)
    n_groups = int(groups.max() + 1) if len(t) else 0
    if n_groups < 2:
        raise ValueError(f"{n_groups} test vehicle(s) left to score: cross-validation by vehicle needs at least 2")
    if k_folds == 1 or k_folds < 0:
        raise ValueError(f"k_folds = {k_folds}: 0 (leave one test vehicle out) or at least 2 grouped folds")
    return grouped_folds(groups, k_folds, seed), n_groups


def _calibration(t, folds, out: pd.DataFrame, final: FleetModel, ext_params, exts, spec, calibrate_on, intervals):
    """With ``calibrate_on``: the calibrated columns added to ``out``, the model's calibration
    record set on ``final`` (:func:`benchkit.fleet.calibrated.analyse_calibration`); the summary's entries."""
    if not calibrate_on:
        return {}
    by_fold = {int(p["fold"]): tuple(p["extensions"]) for p in ext_params}
    cols, cal_summary, final.calibration = analyse_calibration(
        t, folds, by_fold, exts, spec.fuel_estimator, calibrate_on, intervals, lambda tr: _chosen_on(tr, spec)
    )
    for name, v in cols.items():
        out[name] = v
    return cal_summary


def analyse(
    results: pd.DataFrame,
    k_folds: int = 0,
    seed: int = 0,
    attribute_test: str | None = None,
    spec: Specification | None = None,
    intervals: bool = True,
    calibrate_on: tuple[str, ...] = (),
) -> FleetAnalysis:
    """Cross-validated baseline, diagnosis, and the extended model (module docstring).

    ``spec`` (default: benchkit's :class:`Specification`) says how; ``attribute_test`` is the
    shorthand for a default specification with that test (:data:`ATTRIBUTE_TESTS`).
    ``intervals``: the summary's bootstrap intervals over test vehicles (``..._ci90``) and every
    car's 90 % interval with their coverage (:mod:`benchkit.fleet.intervals`); off where only the
    figures are needed, as inside :mod:`benchkit.fleet.audit`. ``calibrate_on`` (``ftp``,
    ``hwfet``): every car also calibrated on its own measured cycle, the others forecast from it
    (:mod:`benchkit.fleet.calibrated`), held out and nested like the rest.
    """
    if spec is not None and attribute_test is not None:
        raise ValueError("give the attribute test in the specification or as attribute_test, not both")
    spec = spec if spec is not None else Specification(attribute_test=attribute_test or "rank")
    t, left_out = _scorable(results)
    folds, n_groups = _folds(t, k_folds, seed)
    base, base_params = cross_validate(t, folds, lambda _: (), spec.fuel_estimator)
    tests = diagnose_fleet(t, base, spec.attribute_test, spec.alpha)
    sig = [x for x in tests if x["significant"]]
    cause = max(sig, key=lambda x: abs(x["effect_pct"]))["cause"] if sig else "none"
    on_all = choose_extensions(tests, spec.cold_start)
    confirmed = None
    if spec.confirm:
        from benchkit.fleet.confirmation import confirmation

        confirmed = confirmation(t, spec, k_folds, seed)
        confirmed["chosen_on_all_cars_not_on_a"] = [e for e in on_all if e not in confirmed["a_to_b"]["chosen"]]
    exts = tuple(confirmed["extensions"]) if confirmed is not None else on_all
    out = t[
        ["row", "make", "model", "test_vehicle_id", "ftp_mpg", "hwfet_mpg", "ftp_bag1_mpg", "ftp_bag3_mpg", _OD]
    ].copy()
    out["fold"] = folds
    for name, v in base.items():
        out[name.replace("x_", "baseline_", 1)] = v
    ext_params: list[dict] = []
    if exts:
        ext_cols, ext_params = cross_validate(t, folds, lambda tr: _chosen_on(tr, spec), spec.fuel_estimator)
        for name, v in ext_cols.items():
            out[name.replace("x_", "extended_", 1)] = v
    chosen = [tuple(p["extensions"]) for p in ext_params]
    final = fit_model(t, exts, spec.fuel_estimator)  # on every scored car: the model for other cars (score_frozen)
    car_intervals = _car_intervals(t, folds, out, ext_params, exts, spec) if intervals else {}
    if intervals:
        final.interval = model_interval(out, t, "extended" if exts else "baseline")
    cal_summary = _calibration(t, folds, out, final, ext_params, exts, spec, calibrate_on, intervals)
    summary = {
        "cars": len(t),
        "test_vehicles": n_groups,
        "folds": int(len(np.unique(folds))),
        "cv": (
            "leave one test vehicle out"
            if len(np.unique(folds)) == n_groups
            else f"{k_folds} folds grouped by test vehicle"
        ),
        "attribute_test": spec.attribute_test,
        "specification": dataclasses.asdict(spec),
        "baseline_params": base_params,
        "extension_params": ext_params,
        "extensions": list(exts),
        "extensions_chosen_on_all_cars": list(on_all),
        **({"confirmation": confirmed} if confirmed is not None else {}),
        "extensions_chosen_in_folds": {"+".join(c) or "none": chosen.count(c) for c in dict.fromkeys(chosen)},
        "final_model": final.params,
        "model": final.to_dict(),
        **domain_records(t, left_out),  # left_out, cars_outside_domain, outside_domain
    }
    summary |= _abs_error_summary(out, "baseline", intervals) | _abs_error_summary(out, "extended", intervals)
    summary |= car_intervals | cal_summary
    return FleetAnalysis(
        table=out, tests=tests, cause=cause, extension=final.describe(), extensions=exts, summary=summary
    )


def score_frozen(
    results: pd.DataFrame, model: FleetModel, calibrate_on: tuple[str, ...] = ()
) -> tuple[pd.DataFrame, dict]:
    """Every car of ``results`` forecast with a model fitted elsewhere (nothing fitted here):
    the per-car table (``frozen_*`` columns) and the summary's median / 90th-percentile errors.

    The honest test of a fleet model: fitted on one table (``analysis.json``'s ``model``), judged
    on the cars of another. Hybrid-like cars are left out as in :func:`analyse`. The per-car 90 %
    intervals (``frozen_<cycle>_lo90_mpg`` / ``_hi90_mpg``) come from the model's own record of
    its held-out residuals, nothing from this table (NaN for a record without one). With
    ``calibrate_on`` every car is also calibrated on its own measured cycle with the model's
    calibration record (:func:`benchkit.fleet.calibrated.score_frozen_calibrated`): nothing is
    fitted here but each car's own factor.
    """
    t, left_out = _scorable(results)
    out = t[["row", "make", "model", "test_vehicle_id", _OD]].copy()
    for name, v in _errors(model.predict(t), t, "frozen").items():
        out[name] = v
    for name, v in frozen_interval_columns(out, model.interval).items():
        out[name] = v
    summary = {"cars": len(t), "model": model.to_dict(), "description": model.describe() or "baseline"}
    summary |= {k: v for k, v in domain_records(t, left_out).items() if k != "left_out"}
    if model.interval is None:
        summary["interval_note"] = "the model record has no held-out residual bounds (fitted before they were kept)"
    summary |= _abs_error_summary(out, "frozen") | coverage_summary(out, t, "frozen")
    if calibrate_on:
        cols, cal = score_frozen_calibrated(t, model.calibration, calibrate_on)
        for name, v in cols.items():
            out[name] = v
        summary["calibrated"] = cal
    return out, summary


__all__ = [
    "ALPHA",
    "MIN_GROUPS",
    "MIN_VARYING_GROUPS",
    "_varying_groups",
    "ATTRIBUTE_TESTS",
    "EXTENSIONS",
    "FleetAnalysis",
    "Specification",
    "analyse",
    "choose_extensions",
    "cross_validate",
    "diagnose_fleet",
    "grouped_folds",
    "holm",
    "implausible_for_a_conventional_car",
    "score_frozen",
    "vehicle_bootstrap_interval",
    "vehicle_means",
]
