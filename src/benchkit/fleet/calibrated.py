"""The fleet analysis' per-car calibration (``benchkit fleet --calibrate-on``): nested figures,
the choice of specification, the record a fitted model keeps, and a frozen model's calibration
on another table (:mod:`benchkit.fleet.calibration` for the method)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd

from benchkit.fleet.calibration import (
    CALIBRATION_CYCLES,
    CALIBRATIONS,
    LEVEL,
    MEASURED,
    TARGETS,
    calibrate_cars,
    calibrated_columns,
    figures,
    model_record,
)
from benchkit.fleet.calibration_choice import choose_calibration
from benchkit.sim.calibration import FACTOR_RANGE


def check_cycles(cycles) -> tuple[str, ...]:
    """The calibration cycles asked for, each once, in order; ValueError for an unknown one."""
    out = tuple(dict.fromkeys(str(c).lower() for c in cycles))
    bad = [c for c in out if c not in CALIBRATION_CYCLES]
    if bad:
        raise ValueError(f"calibrate on {bad}: one of {', '.join(CALIBRATION_CYCLES)}")
    return out


def analyse_calibration(
    t: pd.DataFrame,
    folds: np.ndarray,
    exts_by_fold: dict,
    exts,
    estimator: str,
    cycles,
    intervals: bool = True,
    choose_exts=None,
) -> tuple[dict, dict, dict]:
    """(columns for the analysis table, summary entries, the model's ``calibration`` record).

    The specification is chosen and confirmed on every scored car (the record's, and what
    ``--model-from`` uses), and again on the training cars of each fold for the held-out
    figures (nested), with the fold's extensions: ``exts_by_fold``'s, or where a fold has none
    there, ``choose_exts(train)``'s (the analysis' own rule, :func:`benchkit.fleet.analysis._chosen_on`;
    None: no extensions). The intervals' inner folds choose both again the same way
    (:func:`benchkit.fleet.calibration.nested_residuals`)."""
    from benchkit.fleet.fitted import fit_model

    cycles = check_cycles(cycles)
    choose_exts = choose_exts or (lambda _: ())

    def rule(tr: pd.DataFrame) -> tuple[tuple[str, ...], str]:
        """What one fold's training cars choose: the extensions, then the specification with them."""
        e = tuple(choose_exts(tr))
        return e, choose_calibration(tr, e, estimator, reverse=False)["specification"]

    choice = choose_calibration(t, exts, estimator)
    # every fold chooses its extensions on its own training cars: the whole table's choice (which
    # saw the fold's held-out cars) never decides them, not even where it confirmed none
    by_fold: dict[int, tuple[str, ...]] = {}
    for k in (int(k) for k in np.unique(folds)):
        by_fold[k] = tuple(exts_by_fold[k]) if k in exts_by_fold else tuple(choose_exts(t[folds != k]))
    spec_by_fold = {
        k: choose_calibration(t[folds != k], e, estimator, reverse=False)["specification"] for k, e in by_fold.items()
    }
    summary: dict = {
        "calibration": choice,
        "calibration_chosen_in_folds": dict(Counter(spec_by_fold.values())),
        "calibration_extensions_in_folds": dict(Counter("+".join(e) or "none" for e in by_fold.values())),
    }
    out = t[list(MEASURED.values())].copy()
    cols = calibrated_columns(t, folds, by_fold, spec_by_fold, estimator, cycles, rule, intervals)
    for name, v in cols.items():
        out[name] = v
    for on in cycles:
        summary |= figures(out, "calibrated", on)
    spec = CALIBRATIONS[choice["specification"]]
    record = model_record(out, spec.name, cycles)
    model = fit_model(t, tuple(exts) + tuple(e for e in spec.fleet_terms if e not in exts), estimator)
    record["model"] = model.to_dict()
    record["description"] = spec.description + (f"; fleet model: {model.describe()}" if model.describe() else "")
    return cols, summary, record


def score_frozen_calibrated(t: pd.DataFrame, record: dict | None, cycles) -> tuple[dict, dict]:
    """Every car of ``t`` calibrated on its own measured ``cycles`` with a model fitted elsewhere
    (``record``: a fitted model's ``calibration``): nothing fitted here but each car's factor.
    Columns ``frozen_calibrated_<on>_<figure>_mpg`` / ``_err_pct`` / ``_lo90_mpg`` / ``_hi90_mpg``
    (the bounds from the record alone) and ``frozen_calibrated_<on>_factor``; summary figures."""
    from benchkit.fleet.fitted import FleetModel

    cycles = check_cycles(cycles)
    if record is None:
        raise ValueError("the model record has no calibration (fitted without --calibrate-on): refit it with it")
    spec = CALIBRATIONS.get(str(record.get("specification")))
    if spec is None:
        raise ValueError(f"calibration specification {record.get('specification')!r}: one of {sorted(CALIBRATIONS)}")
    model = FleetModel.from_dict(record["model"])
    cols: dict = {}
    out = t[list(MEASURED.values())].copy()
    summary: dict = {"specification": spec.name, "description": record.get("description", spec.description)}
    for on in cycles:
        if on not in record:
            raise ValueError(
                f"the model record was calibrated on {[c for c in CALIBRATION_CYCLES if c in record]}, not {on}"
            )
        pred, factor = calibrate_cars(model, t, on, spec.parameter)
        p = f"frozen_calibrated_{on}"
        cols[f"{p}_factor"] = factor
        for f, v in pred.items():
            meas = t[MEASURED[f]].to_numpy(float)
            lo, hi = (np.nan if b is None else float(b) for b in record[on].get(f, [None, None]))
            cols |= {
                f"{p}_{f}_mpg": v,
                f"{p}_{f}_err_pct": 100.0 * (v - meas) / meas,
                f"{p}_{f}_lo90_mpg": v * np.exp(lo),
                f"{p}_{f}_hi90_mpg": v * np.exp(hi),
            }
        for name, v in cols.items():
            out[name] = v
        summary |= figures(out, "frozen_calibrated", on)
    return cols, summary


def calibration_lines(s: dict, prefix: str, cycles) -> list[str]:
    """The calibrated figures of a summary for people, one line per calibration cycle."""
    lines = []
    for on in cycles:
        parts = []
        for f in TARGETS[on]:
            key = f"{prefix}_{on}_{f}"
            if f"{key}_median_abs_err_pct" not in s:
                continue
            cov = s.get(f"{key}_coverage90_pct")
            hw = s.get(f"{key}_half_width90_median_pct")
            iv = f", {LEVEL:.0%} interval covers {cov:.1f} % (median half-width {hw:.1f} %)" if cov is not None else ""
            parts.append(
                f"{f.upper()} median {s[f'{key}_median_abs_err_pct']:.1f} %, 90th pct {s[f'{key}_p90_abs_err_pct']:.1f} %{iv}"
            )
        if parts:
            refused = max(s.get(f"{prefix}_{on}_{f}_refused_cars", 0) for f in TARGETS[on])
            lo, hi = FACTOR_RANGE
            note = (
                f" ({refused} car(s) not calibrated: a factor outside {lo:g}..{hi:g}, no forecast)" if refused else ""
            )
            lines.append(f"calibrated on {on.upper()}: " + "; ".join(parts) + note)
    return lines


__all__ = ["analyse_calibration", "calibration_lines", "check_cycles", "score_frozen_calibrated"]
