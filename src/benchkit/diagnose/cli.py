"""`benchkit diagnose`: a drum folder in, cause and gain out."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from benchkit.cli_options import CAMPAIGN, MAP_VERSION, PROCESSED
from benchkit.cli_output import emit_json, err, fail, require_path
from benchkit.cli_output import result as show_result
from benchkit.io.errors import InputError


def register(app: typer.Typer) -> None:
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
    from benchkit import __version__
    from benchkit.diagnose.plots import plot_diagnosis
    from benchkit.diagnose.run import diagnose
    from benchkit.io.atomic import atomic_write_json, atomic_write_parquet
    from benchkit.maps.artefact import find_default_artefact
    from benchkit.maps.lookup import MapLookup

    require_path(folder, "drum folder")
    try:
        art = find_default_artefact(processed, campaign, version)
        dg = diagnose(
            folder, MapLookup(art.maps, "piecewise").torque_loss_nm, MapLookup(art.maps, "interpolated").torque_loss_nm
        )
    except (InputError, ValueError) as exc:
        fail(exc)
    dest = out or processed / "diagnosis" / folder.name
    result = {
        **dg.to_json(),
        "map": {
            "campaign": art.maps.campaign,
            "version": art.version,
            "content_sha256": art.manifest["content_sha256"],
        },
    }
    plots = plot_diagnosis(dg.samples, dg.conditions, dg.cause, dest, dg.cause_effect, dg.torque_top_nm)
    result["plots"] = [str(p) for p in plots]
    if dg.cause != "none":
        from benchkit.diagnose.store import save_extension
        from benchkit.maps.inputs import raw_tree_sha256

        named = [next(t for t in dg.tests if t.cause == c) for c in dg.causes_ranked]
        path, written = save_extension(
            dest / "extensions",
            {
                "cause": dg.cause,
                "extension": dg.cause,
                "parameters": named[0].effect,
                "description": dg.extension,
                "cause_test": named[0].to_dict(),
                "extensions": [{"cause": t.cause, "parameters": t.effect, "cause_test": t.to_dict()} for t in named],
                "training_tests": [c["file"] for c in dg.conditions if not c["held_out"]],
                "held_out_tests": [c["file"] for c in dg.conditions if c["held_out"]],
                "provenance": {
                    "drum_folder": str(folder),
                    "drum_sha256": raw_tree_sha256(folder),
                    "map": result["map"],
                    "benchkit_version": __version__,
                },
            },
        )
        result["extension_artefact"] = str(path)
        err(f"extension {'saved as' if written else 'unchanged, latest'} {path}")
    atomic_write_json(dest / "diagnosis.json", result)
    atomic_write_parquet(dest / "samples.parquet", dg.samples)
    err(
        f"{folder}: {len(dg.conditions)} tests ({sum(c['held_out'] for c in dg.conditions)} held out), map "
        f"{art.maps.campaign} {art.version}"
    )
    lines = [f"{'condition':<10} {'mode':<7} {'measured':>9} {'baseline':>9} {'extended':>9}  held out"]
    for c in dg.conditions:
        lines.append(
            f"{c['condition']:<10} {c['mode']:<7} {c['measured_l_per_100km']:>9.3f} {c['forecast_l_per_100km']:>9.3f} "
            f"{c['extended_l_per_100km']:>9.3f}  {'yes' if c['held_out'] else ''}"
        )
    lines.append(
        "fuel error on the training tests, by cause [% of fuel]: "
        + ", ".join(f"{k} {v:+.2f}" for k, v in dg.attribution_pct.items())
    )
    for t in dg.tests:
        sel = (
            ("" if t.selected else "not selected") if t.eligible else f"not eligible (within-test p = {t.p_within:.2g})"
        )
        lines.append(
            f"  {t.cause:<20} Holm p = {t.p_holm:<9.2g} share {t.share_pct:+6.2f} % (per test {t.share_abs_pct:5.2f} %)  "
            f"{'significant' if t.significant else ''} {'material' if t.material else ''} {sel}"
        )
    lines.append(
        f"cause: {dg.cause}" + (f" (then {', '.join(dg.causes_ranked[1:])})" if len(dg.causes_ranked) > 1 else "")
    )
    lines.append(f"evidence: {dg.evidence}")
    if dg.extension:
        lines.append(f"extension: {dg.extension}")
    lines.append(
        f"held-out max |error|: baseline {dg.baseline_max_abs_error_pct:.2f} %, "
        f"extended {dg.extended_max_abs_error_pct:.2f} %"
    )
    for c in dg.throttle_disagreements:
        lines.append(
            f"WARNING {c['file']}: logged engine torque disagrees with Eq. 1 at the logged throttle by "
            f"{c['median_abs_nm']:.1f} N·m (median; 90th percentile {c['p90_abs_nm']:.1f} N·m; limit "
            f"{c['limit_nm']:.1f} N·m): check the throttle and torque channels and the engine's throttle map"
        )
    show_result("\n".join(lines), as_json)
    for e in dg.excluded:
        err(f"left out {e['file']}: {e['reason']}")
    err(f"wrote {dest}/diagnosis.json, samples.parquet, plots")
    if as_json:
        emit_json(result)
