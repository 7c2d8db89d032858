"""The orchestrator of `benchkit diagnose`: screen, forecast, localise, name, extend, measure the gain.

Every usable drum log is first checked against its own engine and distance
(:mod:`benchkit.diagnose.consistency`); a log that fails a check is left out, named with its
flag. The remaining tests are split once, deterministically: sorted by (condition, mode,
repeat), every second one held out. The cause tests and the extension see only the training
tests; the gain is measured on the held-out ones, which neither ever saw. An extension that
makes the held-out max |error| worse than the baseline's is refused: no cause is named, nothing
is saved, and ``refused_extension`` says what it was and what it did.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from benchkit.diagnose.causes import CAUSES, CauseTest, name_cause, no_load_torque_effects, test_causes
from benchkit.diagnose.consistency import screen
from benchkit.diagnose.extensions import EXTENSIONS, extend, oil_law
from benchkit.diagnose.interval import diagnosed_interval
from benchkit.diagnose.oil_fit import fit_thermal_oil
from benchkit.diagnose.replay import replay
from benchkit.io.drum import DrumFolder, DrumLog, read_drum_folder
from benchkit.sim.build import driveline_from_vehicle
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.model import Driveline
from benchkit.stats import p_phrase

NO_CAUSE = "no candidate is both significant and material"


@dataclass
class Diagnosis:
    """The stage's result; ``to_json`` is the contract's JSON (section 4)."""

    conditions: list[dict]
    baseline_max_abs_error_pct: float
    cause: str
    evidence: str
    extension: str  # every named cause's extension, applied together, largest cause first
    extended_max_abs_error_pct: float
    tests: list[CauseTest] = field(default_factory=list)  # the cause tests (JSON: ``cause_tests``)
    causes_ranked: list[str] = field(default_factory=list)
    attribution_pct: dict = field(default_factory=dict)
    #: every drum test not diagnosed: the reader's faults and the logs left out by a check
    #: (``{"file", "reason", "flags"}``; ``flags`` empty for the reader's)
    excluded: list[dict] = field(default_factory=list)
    #: per test: the results of every check of ``diagnose.consistency``
    log_checks: list[dict] = field(default_factory=list)
    #: the extension refused because it made the held-out error worse (None: none refused)
    refused_extension: dict | None = None
    samples: pd.DataFrame | None = field(default=None, repr=False)
    #: the driveline's top engine torque [N·m] (the engine-map cause's load is T_e / T_top)
    torque_top_nm: float | None = None
    #: the model part of a forecast of the diagnosed car (``benchkit.diagnose.interval``)
    interval: dict | None = None

    @property
    def cause_effect(self) -> dict | None:
        """The named cause's fitted effect (its extension's parameters); None when none is named."""
        return next((t.effect for t in self.tests if t.cause == self.cause), None)

    @property
    def left_out(self) -> list[dict]:
        """The tests a check left out (each with its flags)."""
        return [e for e in self.excluded if e["flags"]]

    def to_json(self) -> dict:
        return {
            "conditions": self.conditions,
            "baseline_max_abs_error_pct": self.baseline_max_abs_error_pct,
            "cause": self.cause,
            "evidence": self.evidence,
            "extension": self.extension,
            "extended_max_abs_error_pct": self.extended_max_abs_error_pct,
            "causes_ranked": self.causes_ranked,
            "cause_tests": [t.to_dict() for t in self.tests],
            "fuel_error_attribution_pct": self.attribution_pct,
            "excluded": self.excluded,
            "log_checks": self.log_checks,
            "refused_extension": self.refused_extension,
            "interval": self.interval,
        }


def split(tests: list[DrumLog]) -> tuple[list[DrumLog], list[DrumLog]]:
    """The drum tests split into training and held-out halves, alternately in (condition, mode, repeat) order.

    With two repeats of every condition and mode, each half has one of them: the extension is
    fitted on one repeat and judged on the other.

    Parameters
    ----------
    tests : list of DrumLog
        The drum folder's tests.

    Returns
    -------
    train : list of DrumLog
        The 1st, 3rd, ... test of that order.
    held_out : list of DrumLog
        The 2nd, 4th, ... test.
    """
    ordered = sorted(tests, key=lambda t: (t.condition, t.mode, t.repeat))
    return ordered[0::2], ordered[1::2]


def diagnose(folder: str | Path, lookup_piecewise, lookup_interpolated) -> Diagnosis:
    """Read the drum folder ``folder`` and diagnose it (:func:`diagnose_drum`)."""
    return diagnose_drum(read_drum_folder(folder), lookup_piecewise, lookup_interpolated)


def _baseline(dl: Driveline, tests: list[DrumLog]) -> dict[str, float]:
    """The baseline forecast of every test [L/100 km]; repeats of a condition share one run."""
    by_condition: dict[tuple[str, str], float] = {}
    for t in tests:
        if (t.condition, t.mode) not in by_condition:
            by_condition[(t.condition, t.mode)] = simulate(dl, get_cycle(t.condition), t.mode).l_per_100km
    return {t.file: by_condition[(t.condition, t.mode)] for t in tests}


def _fit_effects(dl: Driveline, named: list[CauseTest], samples: pd.DataFrame, train: list[DrumLog], ctx: dict) -> None:
    """The named causes' effects, refitted together where the oil is among them (in place)."""
    if not any(c.cause == "oil_temperature" for c in named):
        return
    joint = no_load_torque_effects(samples, [n.cause for n in named])  # one joint fit with the oil's no-load law
    for c in named:
        c.effect.update({k: float(v) for k, v in joint.get(c.cause, {}).items()})
    oil_c = next(c for c in named if c.cause == "oil_temperature")
    # the oil's warming and cooling, from the training logs, on the car with every other named
    # extension applied: the loss heat that warms the oil is the extended car's (the other
    # extensions do not read the log)
    others = extend(dl, [n for n in named if n.cause != "oil_temperature"], train[0], ctx)
    oil, rms_k = fit_thermal_oil(oil_law(others, oil_c.effect), train)
    oil_c.effect.update(
        {
            "oil_heat_capacity_j_per_k": oil.heat_capacity_j_per_k,
            "oil_cooler_w_per_k": oil.cooler_w_per_k,
            "oil_cooler_w_per_k_per_kmh": oil.cooler_w_per_k_per_kmh,
            "oil_fit_rms_k": rms_k,
        }
    )


def _evidence(top: CauseTest) -> str:
    return (
        f"{top.statistic}: Holm-adjusted p {p_phrase(top.p_holm)}, {top.share_abs_pct:.2f} % of fuel on the "
        f"training tests; effect {', '.join(f'{k} = {v:.4g}' for k, v in top.effect.items())}"
    )


def _rows(tests: list[DrumLog], held: list[DrumLog], baseline: dict, extended: dict) -> list[dict[str, Any]]:
    """``Diagnosis.conditions``: the contract's JSON rows, in (condition, mode, repeat) order."""
    held_files = {t.file for t in held}
    return [
        {
            "condition": t.condition,
            "mode": t.mode,
            "repeat": t.repeat,
            "file": t.file,
            "measured_l_per_100km": t.l_per_100km,
            "forecast_l_per_100km": baseline[t.file],
            "extended_l_per_100km": extended[t.file],
            "held_out": t.file in held_files,
        }
        for t in sorted(tests, key=lambda t: (t.condition, t.mode, t.repeat))
    ]


def max_abs_error_pct(rows: list[dict], key: str) -> float:
    """The largest |``key`` - measured| / measured over the held-out rows [%]."""
    return max(
        100.0 * abs(r[key] - r["measured_l_per_100km"]) / r["measured_l_per_100km"] for r in rows if r["held_out"]
    )


def _attribution(cause_tests: list[CauseTest], train: list[DrumLog], baseline: dict) -> dict:
    """One decomposition of the training tests' fuel error: the torque causes of the selected
    subset's joint fit (an unselected one has no part in it), the engine map and the ratio
    schedule; the rest is the driver and noise [% of fuel]."""
    err_train = sum(t.l_per_100km - baseline[t.file] for t in train) / sum(baseline[t.file] for t in train) * 100.0
    attribution = {c.cause: c.share_pct if c.selected is not False else 0.0 for c in cause_tests}
    attribution["driver_and_rest"] = err_train - sum(attribution.values())
    return attribution


def _refusal(named: list[CauseTest], ext_text: str, rows: list[dict], base_err: float, ext_err: float) -> dict:
    return {
        "causes_ranked": [c.cause for c in named],
        "extension": ext_text,
        "baseline_max_abs_error_pct": base_err,
        "extended_max_abs_error_pct": ext_err,
        "extended_l_per_100km": {r["file"]: r["extended_l_per_100km"] for r in rows},
        "reason": f"the extension raised the held-out max |error| from {base_err:.2f} % to {ext_err:.2f} %: "
        "not named as the cause and not saved",
    }


def diagnose_drum(d: DrumFolder, lookup_piecewise, lookup_interpolated) -> Diagnosis:
    """Diagnose loaded drum data against the map lookups (see the module docstrings of the steps).

    Parameters
    ----------
    d : DrumFolder
        The drum folder as read by ``benchkit.io.drum.read_drum_folder``
    lookup_piecewise, lookup_interpolated : callable
        The CVT map's ``torque_loss_nm`` by the two speed rules
    """
    dl = driveline_from_vehicle(d.vehicle, d.vehicle_dir, lookup_piecewise)
    tests, left_out, checks = screen(d.tests, dl.engine, dl.fuel_density_kg_per_l)
    excluded = [{**e, "flags": []} for e in d.excluded] + left_out
    if len(tests) < 2:
        raise ValueError(
            f"{d.folder}: {len(tests)} usable test(s); the diagnosis needs at least 2 (training and held out)"
            + "".join(f"; {e['file']}: {e['reason']}" for e in excluded[:5])
        )
    train, held = split(tests)
    baseline = _baseline(dl, tests)
    samples = pd.concat([replay(t, dl, lookup_interpolated) for t in train], ignore_index=True)
    torque_top = float(max(dl.engine.max_torque_nm))
    cause_tests = test_causes(samples, torque_top) if len(samples) > 50 else []
    named = name_cause(cause_tests)
    extended, ext_text, evidence = dict(baseline), "", NO_CAUSE
    if named:
        ctx = {"loss_interpolated": lookup_interpolated}
        _fit_effects(dl, named, samples, train, ctx)
        evidence = _evidence(named[0])
        ext_text = "; ".join(EXTENSIONS[c.cause].describe(c.effect) for c in named)
        for t in tests:
            extended[t.file] = simulate(extend(dl, named, t, ctx), get_cycle(t.condition), t.mode).l_per_100km
    rows = _rows(tests, held, baseline, extended)
    base_err, ext_err = max_abs_error_pct(rows, "forecast_l_per_100km"), max_abs_error_pct(rows, "extended_l_per_100km")
    refused = None
    if named and ext_err > base_err:  # a harmful extension is never the answer
        refused = _refusal(named, ext_text, rows, base_err, ext_err)
        evidence = f"{named[0].cause} tested significant ({_evidence(named[0])}), but {refused['reason']}"
        named, ext_text, ext_err = [], "", base_err
        rows = _rows(tests, held, baseline, baseline)
    return Diagnosis(
        conditions=rows,
        baseline_max_abs_error_pct=base_err,
        cause=named[0].cause if named else "none",
        evidence=evidence,
        extension=ext_text,
        extended_max_abs_error_pct=ext_err,
        tests=cause_tests,
        causes_ranked=[c.cause for c in named],
        attribution_pct=_attribution(cause_tests, train, baseline),
        excluded=excluded,
        log_checks=checks,
        refused_extension=refused,
        samples=samples,
        torque_top_nm=torque_top,
        interval=diagnosed_interval(rows, dl.notes),
    )


__all__ = ["CAUSES", "Diagnosis", "diagnose", "diagnose_drum", "max_abs_error_pct", "split"]
