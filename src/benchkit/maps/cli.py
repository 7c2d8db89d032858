"""``benchkit maps``: build map artefacts, show a band's map (table, JSON, Figures 4-6), export.

``benchkit maps --speed 2000`` is ``benchkit maps show --speed 2000``. With ``--json`` exactly
one JSON object goes to stdout; messages go to stderr. Bad input: a message, exit status 1.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Optional

import typer

from benchkit.cli_options import CAMPAIGN, MAP_VERSION, PROCESSED, with_shared_options
from benchkit.cli_output import emit_json as _emit_json
from benchkit.cli_output import err as _err
from benchkit.cli_output import fail as _fail
from benchkit.cli_output import require_output_location, require_path
from benchkit.cli_output import result as _result
from benchkit.io.errors import InputError

PROCESSED_DEFAULT = Path("processed")

_Processed, _Campaign, _Version = PROCESSED, CAMPAIGN, MAP_VERSION
#: the options ``maps --speed N`` and ``maps show --speed N`` share (``show`` takes them by name)
SHOW_OPTIONS = (
    ("ratio", Optional[float], typer.Option(None, "--ratio", help="Show the Figure 6 view at this grid ratio.")),
    ("campaign", Optional[str], CAMPAIGN),
    ("version", str, MAP_VERSION),
    ("processed", Path, PROCESSED),
    ("as_json", bool, typer.Option(False, "--json", help="Print the grid values with bounds as JSON.")),
    ("plots_dir", Optional[Path], typer.Option(None, "--plots-dir", help="Where to write the PNGs.")),
    ("no_plots", bool, typer.Option(False, "--no-plots", help="Do not write the PNGs.")),
)


# the command's choices (a test in tests/test_cli.py holds LookupMethod equal to the keys of
# benchkit.maps.lookup.LOOKUP_METHODS and Bound to those of benchkit.maps.lookup.BOUNDS)
#: ``maps build --torque-axis``: the torque the map's grid is indexed by
TorqueAxis = StrEnum("TorqueAxis", {"CVT_INPUT": "cvt_input", "SET": "set"})
#: ``maps export --format``: the keys of ``benchkit.maps.export.EXPORT_FORMATS``
ExportFormat = StrEnum("ExportFormat", {"VTLM": "vtlm", "CSV": "csv", "XLSX": "xlsx"})
#: ``--method``: the map lookup
LookupMethod = StrEnum("LookupMethod", {"PIECEWISE": "piecewise", "INTERPOLATED": "interpolated"})
#: ``--bound``: the torque-loss bound
Bound = StrEnum("Bound", {"MEAN": "mean", "LOWER": "lower", "UPPER": "upper"})


def show(
    speed: float,
    ratio: Optional[float],
    campaign: Optional[str],
    version: str,
    processed: Path,
    as_json: bool,
    plots_dir: Optional[Path],
    no_plots: bool,
) -> None:
    """The ``show`` command body (also run by ``benchkit maps --speed N``).

    Parameters
    ----------
    speed : float
        The speed band to show [r/min].
    ratio : float or None
        With a value, the Figure 6 view at this grid ratio [-].
    campaign : str or None
        The campaign whose map to show (None: the default one, ``benchkit.cli_options.CAMPAIGN``).
    version : str
        The map artefact version (``latest``, ``v0002`` or ``2``).
    processed : Path
        The processed root holding ``<campaign>/maps/``.
    as_json : bool
        Print the grid values with bounds as one JSON object instead of the table.
    plots_dir : Path or None
        Where to write the PNGs (None: beside the map).
    no_plots : bool
        Write no PNG.
    """
    from benchkit.maps.show import show_map, summary_lines, view_json, view_table

    try:
        view = show_map(processed, campaign, version, speed, ratio, plots=not no_plots, plots_dir=plots_dir)
    except (InputError, ValueError, OSError) as exc:
        _fail(exc)
    for line in summary_lines(view):
        _err(line)
    if as_json:
        _emit_json(view_json(view))
    else:
        _result(view_table(view))


def register(app: typer.Typer) -> None:
    """Add the ``maps`` command group to the root ``app``."""
    maps_app = typer.Typer(help="Torque-loss / efficiency maps: build, show (Figures 4-6), export.")

    @maps_app.callback(invoke_without_command=True)
    @with_shared_options(*SHOW_OPTIONS)
    def maps_main(
        ctx: typer.Context,
        speed: Optional[float] = typer.Option(None, "--speed", help="Speed band to show, in r/min (e.g. 2000)."),
        **options,
    ) -> None:
        """Show a band's map (same as `maps show`), or run a subcommand."""
        if ctx.invoked_subcommand is not None:
            return
        if speed is None:
            typer.echo(ctx.get_help(), err=True)
            _err("error: give --speed (e.g. --speed 2000) or a subcommand")
            raise typer.Exit(2)  # a usage error
        show(speed, **options)

    @maps_app.command("show")
    @with_shared_options(*SHOW_OPTIONS)
    def show_cmd(
        speed: float = typer.Option(..., "--speed", help="Speed band, in r/min (e.g. 2000)."),
        **options,
    ) -> None:
        """Print a band's efficiency map (ratio x torque) and write Figures 4-6 as PNG."""
        show(speed, **options)

    maps_app.command("build")(build_cmd)
    maps_app.command("export")(export_cmd)
    app.add_typer(maps_app, name="maps")


def build_cmd(
    processed_root: Path = typer.Argument(..., help="Processed root with <campaign>/points.parquet."),
    campaign: Optional[str] = typer.Option(None, "--campaign", help="Only this campaign."),
    raw: Optional[Path] = typer.Option(None, "--raw", help="Raw root: record a hash of <raw>/<campaign>/."),
    torque_axis: TorqueAxis = typer.Option(
        "cvt_input", "--torque-axis", help="Measured CVT input torque or the set point."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the result as one JSON object."),
) -> None:
    """Build a map artefact version for every campaign (skipped when unchanged)."""
    from benchkit.maps.build import BuildSettings
    from benchkit.maps.stage import build_reduced, select_campaigns

    require_path(processed_root, "folder")
    require_output_location(processed_root, "the map artefacts")
    try:
        settings = BuildSettings(torque_axis=torque_axis.value)
        names = select_campaigns(processed_root, campaign)
    except (InputError, ValueError) as exc:
        _fail(exc)
    builds = build_reduced(processed_root, names, settings, raw_root=raw)
    for b in builds:
        _err(_build_message(b))
    failed = [b for b in builds if "error" in b]
    if as_json:
        _emit_json({"campaigns": [b["build"] for b in builds if "build" in b], "failed": failed})
    if failed:
        raise typer.Exit(1)


def _build_message(b: dict) -> str:
    """The line ``maps build`` prints on stderr for one campaign of :func:`build_reduced`."""
    name, res = b["campaign"], b.get("build")
    if res is None:
        return f"error: campaign {name}: {b['error']}"
    if res["written"]:
        return (
            f"campaign {name}: wrote {res['path']} ({res['n_cells']} cells, {res['n_filled']} filled, "
            f"content {res['content_sha256'][:12]})"
        )
    return (
        f"campaign {name}: unchanged, latest {res['version']} has the same content hash "
        f"{res['content_sha256'][:12]}; nothing written"
    )


def export_cmd(
    out: Path = typer.Option(..., "--out", help="Folder to write into."),
    fmt: ExportFormat = typer.Option(
        "vtlm", "--format", help="vtlm (one file per ratio), csv, or xlsx (one sheet per band)."
    ),
    method: LookupMethod = typer.Option("piecewise", "--method", help="Lookup method for the vtlm rows."),
    bound: Bound = typer.Option("mean", "--bound", help="Torque-loss bound (vtlm)."),
    campaign: Optional[str] = _Campaign,
    version: str = _Version,
    processed: Path = _Processed,
    as_json: bool = typer.Option(False, "--json", help="Print the written paths as JSON."),
) -> None:
    """Export a map version to VECTO .vtlm files, a CSV table or an Excel workbook."""
    from benchkit.maps.artefact import find_artefact
    from benchkit.maps.export import export_artefact

    require_output_location(out, "the exported map")
    try:
        art = find_artefact(processed, campaign, version)
        paths = export_artefact(art, out, fmt.value, method=method.value, bound=bound.value)
    except (InputError, ValueError, OSError) as exc:
        _fail(exc)
    for p in paths:
        _err(f"wrote {p}")
    if as_json:
        _emit_json({"campaign": art.maps.campaign, "version": art.version, "files": [str(p) for p in paths]})
