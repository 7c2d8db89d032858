"""`benchkit diagnose`: a drum folder in, cause and gain out."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from benchkit.cli_options import CAMPAIGN, MAP_VERSION, PROCESSED
from benchkit.cli_output import emit_json, err, fail, require_output_location, require_path
from benchkit.cli_output import result as show_result
from benchkit.io.errors import InputError


def register(app: typer.Typer) -> None:
    """Add the ``diagnose`` command to the root ``app`` (a ``typer.Typer``, ``benchkit.cli.app``)."""
    app.command("diagnose")(diagnose_cmd)


def diagnose_cmd(
    folder: Path = typer.Argument(..., help="Drum-test folder (data contract section 2)."),
    processed: Path = PROCESSED,
    campaign: Optional[str] = CAMPAIGN,
    version: str = MAP_VERSION,
    out: Optional[Path] = typer.Option(
        None, "--out", help="Report folder (default: processed/diagnosis/<folder name>)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the contract's JSON on stdout."),
) -> None:
    """Show what the simulation gets wrong on measured drum data, name the cause, extend, measure the gain."""
    from benchkit.diagnose.command import DiagnosisWriteError, diagnose_to_folder
    from benchkit.diagnose.records import text

    require_path(folder, "drum folder")
    dest = out or processed / "diagnosis" / folder.name
    require_output_location(dest, "the diagnosis")
    try:
        run = diagnose_to_folder(folder, processed, campaign, version, dest)
    except (InputError, ValueError, DiagnosisWriteError) as exc:
        fail(exc)
    dg, result = run.diagnosis, run.result
    if run.extension_written is not None:
        err(f"extension {'saved as' if run.extension_written else 'unchanged, latest'} {result['extension_artefact']}")
    err(
        f"{folder}: {len(dg.conditions)} tests ({sum(c['held_out'] for c in dg.conditions)} held out), map {run.map_label}"
    )
    show_result(text(result), as_json)
    for e in dg.excluded:
        err(f"left out {e['file']}: {e['reason']}")
    if dg.refused_extension:
        err(f"refused: {dg.refused_extension['reason']}")
    err(f"wrote {dest}/diagnosis.json, samples.parquet, plots")
    if as_json:
        emit_json(result)
