"""`benchkit fleet`: forecast an EPA-style fleet table and diagnose it."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Optional

import typer

from benchkit.backends.options import BACKEND, SCHEDULER, WORKERS, BackendName, open_backend
from benchkit.cli_options import CAMPAIGN, MAP_VERSION, PROCESSED, choice_metavar, renamed_choice
from benchkit.cli_output import (
    emit_json,
    err,
    fail,
    json_text,
    progress_bar,
    reporting_write_failures,
    require_output_location,
    require_path,
    result,
)
from benchkit.io.engine_names import RENAMED_ENGINES  # former --engine values, refused naming the new one
from benchkit.io.errors import InputError
from benchkit.stats import p_phrase


class FleetEngine(StrEnum):
    """``--engine``: the keys of ``benchkit.sim.engines.ENGINE_OPTIONS`` (a test holds them equal)."""

    SCALED_MAP = "scaled-map"
    ENGINE_MODEL = "engine-model"
    ENGINE_MODEL_SATURN = "engine-model-saturn"


class AttributeTest(StrEnum):
    """``--attribute-test``: the keys of ``benchkit.fleet.analysis.ATTRIBUTE_TESTS`` (a test holds them equal)."""

    RANK = "rank"
    OLS_CLUSTERED = "ols_clustered"


class CalibrationCycle(StrEnum):
    """``--calibrate-on``: the keys of ``benchkit.fleet.calibration.CALIBRATION_CYCLES`` (a test holds them equal)."""

    FTP = "ftp"
    HWFET = "hwfet"


def register(app: typer.Typer) -> None:
    """Add the ``fleet`` command to the root ``app`` (a ``typer.Typer``, ``benchkit.cli.app``)."""
    app.command("fleet")(reporting_write_failures(_folder)(fleet_cmd))


def _folder(table: Path, processed: Path, out: Optional[Path] = None, **_) -> Path:
    """Where the fleet command writes: ``<out>/<table name>``, ``out`` under ``--processed`` by default."""
    return (out or processed / "fleet") / table.stem


def fleet_cmd(
    table: Path = typer.Argument(..., help="Fleet CSV with the EPA Test Car List columns (extra columns allowed)."),
    processed: Path = PROCESSED,
    campaign: Optional[str] = CAMPAIGN,
    version: str = MAP_VERSION,
    backend: BackendName = BACKEND,
    workers: int = WORKERS,
    scheduler: Optional[str] = SCHEDULER,
    folds: int = typer.Option(
        0, "--folds", min=0, help="Cross-validation folds grouped by test vehicle; 0: leave one test vehicle out."
    ),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Where results, the analysis and plots go (default: <processed>/fleet)."
    ),
    attribute_test: AttributeTest = typer.Option(
        "rank",
        "--attribute-test",
        help="How attributes are tested: rank (Spearman over test-vehicle means) or ols_clustered (OLS over cars).",
    ),
    engine: FleetEngine = typer.Option(
        "scaled-map",
        "--engine",
        parser=renamed_choice(FleetEngine, RENAMED_ENGINES, "--engine"),
        metavar=choice_metavar(FleetEngine),
        help="Engine of every generic car: scaled-map (the 1991 Saturn map scaled "
        "to the power), engine-model-saturn (benchkit's engine model from displacement, "
        "cylinders and power, the Saturn map's coefficients) or engine-model (the same, "
        "efficiency fitted on the EPA fleet).",
    ),
    model_from: Optional[Path] = typer.Option(
        None,
        "--model-from",
        help="analysis.json of an earlier run on another table: also forecast these cars "
        "with that fitted model, fitting nothing here.",
    ),
    calibrate_on: list[CalibrationCycle] = typer.Option(
        [],
        "--calibrate-on",
        help="Also calibrate every car on its own measured cycle (ftp or hwfet; repeat for both) and "
        "forecast the other cycle and the FTP bags from it, held out, with 90 % intervals; with "
        "--model-from, the frozen model's calibration too (nothing fitted here but each car's factor).",
    ),
    as_json: bool = typer.Option(False, "--json", help="One JSON object: a record per car and the summary."),
) -> None:
    """Forecast FTP-75 (per bag, EPA-weighted) and HWFET for every car; name what explains the errors."""
    require_path(table, "file")
    if model_from is not None:
        require_path(model_from, "file")
    if folds == 1:
        fail(InputError(table, "--folds 1 leaves nothing to train on: give 0 (leave one test vehicle out) or >= 2"))
    folder = require_output_location(_folder(table, processed, out), "the fleet results")
    ft, art, frozen_model = _inputs(table, processed, campaign, version, model_from, engine)
    res = _forecast_cars(ft, art, engine, backend, workers, scheduler)
    failed = res[res["error"] != ""]
    for _, r in failed.iterrows():
        err(f"car {r['test_vehicle_id']} ({r['make']} {r['model']}) failed: {r['error']}")
    from benchkit.fleet.run import joined_results

    merged = joined_results(ft.rows, res)
    ok = merged[merged["error"] == ""]
    cycles = tuple(c.value for c in calibrate_on)
    a, frozen = _analysis(ok, table, folds, attribute_test.value, frozen_model, model_from, cycles)
    summary = _write(a, ok, folder, table, art, engine, ft, failed, frozen)
    _print(a, summary, frozen, model_from, ft, as_json)
    for line in _calibrated_lines(summary, frozen, cycles):
        result(line, as_json)
    err(f"  wrote {folder}/results.parquet, analysis.json, plots")
    if as_json:
        emit_json({**summary, "cars": a.table.to_dict("records")})


def _inputs(table: Path, processed: Path, campaign, version: str, model_from, engine):
    """(the fleet table, the map artefact, the frozen model or None); InputError -> exit 1."""
    from benchkit.fleet.vehicles import ENGINES
    from benchkit.io.fleet import read_fleet
    from benchkit.maps.artefact import find_default_artefact

    if engine not in ENGINES:
        fail(InputError(engine, f"unknown --engine; available: {', '.join(ENGINES)}"))
    try:
        ft = read_fleet(table)
        art = find_default_artefact(processed, campaign, version)
        frozen_model = _read_model(model_from) if model_from is not None else None
    except InputError as exc:
        fail(exc)
    for r in ft.refused:
        err(f"left out: {r['reason']}")
    if ft.rows.empty:
        fail(InputError(table, "no usable rows"))
    return ft, art, frozen_model


def _forecast_cars(ft, art, engine, backend, workers: int, scheduler):
    """Every car forecast on the backend (``benchkit.fleet.run.run_fleet``), a progress bar on a terminal."""
    import sys

    import pandas as pd

    from benchkit.fleet.run import run_fleet
    from benchkit.fleet.vehicles import GenericDefaults
    from benchkit.maps.lookup import MapLookup

    with (
        open_backend(backend, workers, scheduler) as be,
        progress_bar("forecasting cars", sys.stderr.isatty()) as on_progress,
    ):
        return pd.DataFrame(
            run_fleet(
                ft.rows.to_dict("records"),
                MapLookup(art.maps, "piecewise"),
                be,
                defaults=GenericDefaults(engine=engine),
                on_progress=on_progress,
            )
        )


def _analysis(ok, table: Path, folds: int, attribute_test: str, frozen_model, model_from, cycles=()):
    """The cross-validated analysis and, with a frozen model, its scores here (merged into the table)."""
    from benchkit.fleet.analysis import analyse, score_frozen

    try:
        a = analyse(ok, k_folds=folds, attribute_test=attribute_test, calibrate_on=cycles)
    except ValueError as exc:
        fail(InputError(table, str(exc)))
    frozen = None
    if frozen_model is not None:
        try:
            frozen_table, frozen = score_frozen(ok, frozen_model, cycles)
        except ValueError as exc:
            fail(InputError(model_from, str(exc)))
        frozen["fitted_on"] = str(model_from)
        a.table = a.table.merge(
            frozen_table.drop(columns=["make", "model", "test_vehicle_id", "outside_domain_reason"]),
            on="row",
            how="left",
        )
    return a, frozen


def _write(a, ok, folder: Path, table: Path, art, engine, ft, failed, frozen) -> dict:
    """results.parquet, the plots and analysis.json; returns the summary written."""
    from benchkit.fleet.models import ATTRIBUTES, with_attributes
    from benchkit.fleet.plots import plot_fleet
    from benchkit.io.atomic import atomic_write_parquet, atomic_write_text

    atomic_write_parquet(folder / "results.parquet", a.table)
    cars = a.table[["row"]].merge(with_attributes(ok), on="row")
    attr_col = ATTRIBUTES[a.cause][0] if a.cause in ATTRIBUTES else None
    extra = {ATTRIBUTES[e][0]: cars[ATTRIBUTES[e][0]] for e in a.extensions if e in ATTRIBUTES and e != a.cause}
    plots = plot_fleet(a.table, cars[attr_col] if attr_col else None, attr_col or a.cause, folder, extra)
    summary = {
        "table": str(table),
        "map": {"campaign": art.maps.campaign, "version": art.version},
        "engine": engine,
        "cause": a.cause,
        "extension": a.extension,
        "tests": a.tests,
        **{("cars_scored" if k == "cars" else k): v for k, v in a.summary.items()},  # "cars": the records only
        "refused_rows": ft.refused,
        "failed_cars": failed[["row", "test_vehicle_id", "error"]].to_dict("records"),
        "plots": [str(p) for p in plots],
        **({"frozen": frozen} if frozen else {}),
    }
    try:
        atomic_write_text(folder / "analysis.json", json_text(summary, sort_keys=True))
    except ValueError as exc:
        fail(f"analysis.json not written: {exc} (a benchkit bug: please report it)")
    return summary


def _print(a, summary: dict, frozen, model_from, ft, as_json: bool) -> None:
    """The result for people (stdout, or stderr with --json)."""
    s = a.summary
    result(
        f"{s['cars']} cars scored ({s['cars_outside_domain']} of them outside the generic model's domain, "
        f"{len(s['left_out'])} left out as implausible for a conventional car or far off the fleet, "
        f"{len(ft.refused)} rows refused, {len(summary['failed_cars'])} failed); {s['test_vehicles']} test "
        f"vehicles, cross-validated: {s['cv']}; in brackets: 90 % intervals over test vehicles (bootstrap)",
        as_json,
    )
    for model in ("baseline", "extended"):
        if f"{model}_ftp_median_abs_err_pct" in s:
            result(f"  {model:8s}: {_errors_line(s, model)}", as_json)
            if f"{model}_ftp_coverage90_pct" in s:
                result(f"            {_coverage_line(s, model)}", as_json)
    top = next((x for x in a.tests if x["cause"] == a.cause), None)
    result(
        f"  cause: {a.cause}"
        + (f" ({top['evidence']}: {top['effect_pct']:+.1f} %, Holm p {p_phrase(top['p_holm'])})" if top else ""),
        as_json,
    )
    for x in a.tests:
        if x["significant"] and x["cause"] != a.cause:
            result(
                f"  also significant: {x['cause']}"
                + (f" ({x['target']})" if "target" in x else "")
                + f": {x['effect_pct']:+.1f} %{' per SD' if 'target' in x else ''}, Holm p {p_phrase(x['p_holm'])}",
                as_json,
            )
    for line in _confirmation_lines(s["confirmation"]) if "confirmation" in s else []:
        result(line, as_json)
    if a.extension:
        result(f"  extended model: {a.extension}", as_json)
        chosen = ", ".join(f"{k} in {v}" for k, v in s["extensions_chosen_in_folds"].items())
        result(f"  chosen again on the training cars of each fold (nested): {chosen} of {s['folds']} folds", as_json)
    if frozen and "frozen_ftp_median_abs_err_pct" in frozen:
        result(
            f"  frozen model from {model_from} (fitted there, nothing fitted here; {frozen['description']}): "
            f"{_errors_line(frozen, 'frozen')}",
            as_json,
        )
        if "frozen_ftp_coverage90_pct" in frozen:
            result(f"            {_coverage_line(frozen, 'frozen')}", as_json)
    for x in s["left_out"]:
        err(f"  left out {x['test_vehicle_id']} ({x['make']} {x['model']}): {x['excluded_reason']}")
    for x in s["outside_domain"]:
        err(
            f"  note: scored, outside the domain {x['test_vehicle_id']} ({x['make']} {x['model']}): {x['outside_domain_reason']}"
        )


def _calibrated_lines(summary: dict, frozen, cycles) -> list[str]:
    """The calibrated figures (``--calibrate-on``): the choice, held out, and the frozen model's."""
    from benchkit.fleet.calibrated import calibration_lines

    if not cycles:
        return []
    c = summary["calibration"]
    ab = c["a_to_b"]
    lines = [
        f"  per-car calibration: {c['specification']} (chosen on A: {ab['chosen']}"
        + (f", {'confirmed' if ab.get('confirmed') else 'not confirmed'} on B" if "confirmed" in ab else "")
        + f"; chosen again in each fold: {', '.join(f'{k} in {v}' for k, v in summary['calibration_chosen_in_folds'].items())})"
    ]
    lines += [f"    {x}" for x in calibration_lines(summary, "calibrated", cycles)]
    if frozen and "calibrated" in frozen:
        lines.append(
            f"  frozen model, each car calibrated on its own measurement ({frozen['calibrated']['description']}):"
        )
        lines += [f"    {x}" for x in calibration_lines(frozen["calibrated"], "frozen_calibrated", cycles)]
    return lines


def _coverage_line(s: dict, prefix: str) -> str:
    def part(cyc: str) -> str:
        cov = s.get(f"{prefix}_{cyc}_coverage90_pct")
        hw = s.get(f"{prefix}_{cyc}_half_width90_median_pct")
        return f"{cyc.upper()} {cov:.1f} % of cars" + (f" (median half-width {hw:.1f} %)" if hw == hw else "")

    return f"per-car 90 % intervals cover the measurement: {part('ftp')}, {part('hwfet')}"


def _confirmation_lines(c: dict) -> list[str]:
    """The confirmation block (``benchkit.fleet.confirmation``) in a few lines."""
    h = c["halves"]
    lines = [
        f"  confirmation split ({c['rule']}): A {h['A']['test_vehicles']} test vehicles, B {h['B']['test_vehicles']}"
    ]
    for key, (one, other), note in (
        ("a_to_b", ("A", "B"), "decides the default model"),
        ("b_to_a", ("B", "A"), "for information"),
    ):
        if key not in c:
            continue
        r = c[key]
        refused = "; ".join(f"{e} refused ({why})" for e, why in r["refused"].items())
        lines.append(
            f"    chosen on {one}: {', '.join(r['chosen']) or 'none'}; confirmed on {other}: "
            f"{', '.join(r['confirmed']) or 'none'}"
            + (f"; {refused}" if refused else "")
            + (f" ({r['note']})" if "note" in r else "")
            + f" [{note}]"
        )
    if c.get("chosen_on_all_cars_not_on_a"):
        lines.append(
            f"    chosen on all cars but not on half A, so not in the default model: "
            f"{', '.join(c['chosen_on_all_cars_not_on_a'])}"
        )
    return lines


def _errors_line(summary: dict, prefix: str) -> str:
    def fig(cyc: str, q: str) -> str:
        key = f"{prefix}_{cyc}_{q}_abs_err_pct"
        ci = summary.get(f"{key}_ci90")
        return f"{summary[key]:.1f} %" + (f" ({ci[0]:.1f}..{ci[1]:.1f})" if ci else "")

    return (
        f"FTP |error| median {fig('ftp', 'median')}, 90th pct {fig('ftp', 'p90')}; "
        f"HWFET median {fig('hwfet', 'median')}, 90th pct {fig('hwfet', 'p90')}"
    )


def _read_model(path: Path):
    """The fitted fleet model of an earlier run's ``analysis.json`` (its ``model``), or of a bare
    model record; InputError naming the file and what is wrong."""
    import json

    from benchkit.fleet.models import FleetModel

    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(path, "model file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not JSON: {exc}") from None
    record = doc.get("model", doc) if isinstance(doc, dict) else doc
    try:  # every key checked, the error naming it (analysis.json: under "model")
        return FleetModel.from_dict(record, where="model." if record is not doc else "")
    except ValueError as exc:
        raise InputError(path, str(exc)) from None
