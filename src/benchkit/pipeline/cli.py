"""`benchkit pipeline`: the nightly run, with a lock and a scheduler-friendly exit status."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from benchkit.backends.options import BACKEND, SCHEDULER, WORKERS, BackendName, open_backend
from benchkit.cli_output import emit_json, err

#: exit statuses
OK, FAILED, LOCKED = 0, 1, 3


def register(app: typer.Typer) -> None:
    """Add the ``pipeline`` command to the root ``app`` (a ``typer.Typer``, ``benchkit.cli.app``)."""
    app.command("pipeline")(pipeline_cmd)


def pipeline_cmd(
    raw: Path = typer.Option(Path("raw"), "--raw", help="Root of the campaign folders."),
    processed: Path = typer.Option(Path("processed"), "--processed", help="Output root."),
    drums: Optional[Path] = typer.Option(None, "--drums", help="Root of drum-test folders to diagnose (optional)."),
    sweeps: Optional[Path] = typer.Option(
        None, "--sweeps", help="Folder of sweep specs to run incrementally (optional)."
    ),
    wait: bool = typer.Option(False, "--wait", help="Wait for another run's lock instead of exiting."),
    conditions: str = typer.Option(
        "nedc:driver,hwfet:driver,const90:cruise",
        "--conditions",
        help="Forecast conditions, condition:mode separated by commas.",
    ),
    backend: BackendName = BACKEND,
    workers: int = WORKERS,
    scheduler: Optional[str] = SCHEDULER,
    as_json: bool = typer.Option(False, "--json", help="Print the run summary as one JSON object."),
) -> None:
    """Reduce, map and forecast everything that changed (exit 0 ok, 1 something failed, 3 locked).

    With ``--json`` stdout holds one JSON object in every case, also when the lock is held."""
    from benchkit.pipeline.lock import LockedError, pipeline_lock
    from benchkit.pipeline.run import run_pipeline
    from benchkit.reduce.campaign import ReduceSettings

    conds = tuple(tuple(c.split(":", 1)) if ":" in c else (c, "driver") for c in conditions.split(",") if c)
    try:
        with pipeline_lock(processed, wait=wait):
            with open_backend(backend, workers, scheduler) as be:
                s = run_pipeline(
                    raw,
                    processed,
                    conditions=conds,
                    drums=drums,
                    backend=be,
                    sweeps=sweeps,
                    settings=ReduceSettings(workers=workers),
                )  # --workers reaches the reduce step
    except LockedError as exc:
        _stop(str(exc), LOCKED, as_json)
    except OSError as exc:  # a read-only or full output folder: a message, never a traceback
        from benchkit.io.atomic import output_error

        _stop(
            f"{output_error(processed, exc)}; what was committed before stays readable, the next run redoes the rest",
            FAILED,
            as_json,
        )
    if s.did_nothing and not s.errors:
        err(
            f"nothing changed: {len(s.skipped)} campaign(s) up to date, {len(s.forecasts_skipped)} forecast(s), "
            f"{len(s.diagnoses_skipped)} diagnosis(es) and {len(s.sweeps_skipped)} sweep(s) current ({s.seconds:.1f} s)"
        )
    else:
        maps = [m["campaign"] + " " + m["version"] for m in s.maps_written]
        diagnosed = [d["folder"] + ": " + d["cause"] for d in s.diagnosed]
        swept = [f"{w['sweep']} ({w['computed']} of {w['rows']} rows computed)" for w in s.sweeps_run]
        err(
            f"reduced {s.reduced or 'none'}, up to date {s.skipped or 'none'}; maps written: {maps or 'none'}; "
            f"forecasts run {len(s.forecasts_run)}, current {len(s.forecasts_skipped)}; diagnosed "
            f"{diagnosed or 'none'}; sweeps run {swept or 'none'}, current {len(s.sweeps_skipped)} ({s.seconds:.1f} s)"
        )
    for stage, why in list(s.reasons.items())[:20]:
        err(f"  redone: {stage}: {why}")
    for p in s.problems[:20]:
        err(f"  problem: {p}")
    for e in s.errors:
        err(f"  error: {e}")
    err(f"  summary: {processed}/pipeline/last.json")
    if as_json:
        emit_json({**s.to_dict(), "locked": False})
    raise typer.Exit(FAILED if s.errors else OK)


def _stop(message: str, code: int, as_json: bool) -> None:
    """A run that did not get going (locked, or its output root unwritable): the message on
    stderr and, with ``--json``, one JSON object all the same (the summary's keys, empty, with the
    message under ``errors`` and ``locked`` saying which); exit ``code``."""
    from datetime import datetime, timezone

    from benchkit.pipeline.run import PipelineSummary

    err(f"error: {message}")
    if as_json:
        started = datetime.now(timezone.utc).isoformat(timespec="seconds")
        emit_json({**PipelineSummary(started_utc=started, errors=[message]).to_dict(), "locked": code == LOCKED})
    raise typer.Exit(code)
