"""`benchkit forecast` and `benchkit variogram`: thin commands over ``benchkit.sim``."""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Optional

import typer

from benchkit.cli_options import CAMPAIGN, MAP_VERSION, PROCESSED
from benchkit.cli_output import emit_json, err, fail, require_output_location, require_path, result
from benchkit.io.errors import InputError
from benchkit.maps.cli import LookupMethod


class DriverMode(StrEnum):
    """``--mode``: the keys of ``benchkit.sim.driver.DRIVER_MODES`` (listed here so that ``--help``
    imports no simulator; a test holds the two equal)."""

    DRIVER = "driver"
    CRUISE = "cruise"


def register(app: typer.Typer) -> None:
    """Add the ``forecast``, ``compare`` and ``variogram`` commands to the root ``app`` (a ``typer.Typer``, ``benchkit.cli.app``)."""
    app.command("forecast")(forecast_cmd)
    app.command("compare")(compare_cmd)
    app.command("variogram")(variogram_cmd)


_CONDITION_OPTION = typer.Argument(
    "nedc", help="Cycle name (nedc, udc, eudc, hwfet, udds, ftp75, us06, wltc, const<v>) or a CSV."
)

_PRESET_OPTION = typer.Option(
    None,
    "--preset",
    help="Vehicle preset: paper-car (the default: engine engine-model, benchkit's engine "
    "model of a 3.5 L V6, efficiency fitted on the EPA fleet), paper-car-engine-model-saturn "
    "(the same, coefficients of the 1991 Saturn map) or paper-car-scaled-map "
    "(the Saturn 1.9 L map scaled to 249 kW); docs/engine-model.md.",
)

_VEHICLE_OPTION = typer.Option(None, "--vehicle", help="vehicle.json (data contract section 3) instead of a preset.")

_SCHEDULE_OPTION = typer.Option(
    None, "--schedule", help="Ratio schedule CSV (vehicle_speed_kmh, throttle_pct, input_speed_rpm)."
)

_METHOD_OPTION = typer.Option("piecewise", "--method", help="Map lookup: piecewise (Eq. 45) or interpolated.")

_MODE_OPTION = typer.Option("driver", "--mode", help="Driver model: driver (human-like) or cruise (tight).")

_JSON_OPTION = typer.Option(False, "--json", help="Print the result as one JSON object on stdout.")

_ALL_OPTION = typer.Option(
    False, "--all", help="Every condition of the paper's Tables 4 and 5, against the drum tests."
)

_CALIBRATE_OPTION = typer.Option(
    True, "--calibrate/--no-calibrate", help="With --all: fit the one fuel-map factor (on --calibrate-on)."
)

_CALIBRATE_ON_OPTION = typer.Option(
    None,
    "--calibrate-on",
    help="CONDITION[:MODE] measured on this car (a --drum folder's tests, or the paper car's drum tests with "
    "the sample campaign): fit the car's fuel-map factor on it and forecast from it, beside the "
    "uncalibrated forecast, with the interval of its held-out tests. With --all: the condition the "
    "factor is fitted on (default const90:cruise).",
)

_DRUM_OPTION = typer.Option(
    None,
    "--drum",
    help="Drum-test folder (data contract section 2): its vehicle.json is the car, its tests "
    "the measured values for --calibrate-on.",
)

_OUT_OPTION = typer.Option(
    Path("processed/forecasts"),
    "--out",
    help="Root of the outputs: they go to OUT/<campaign>/<map version>/<car>/<cycle>-<mode>/.",
)

_FUEL_SCALE_OPTION = typer.Option(
    1.0,
    "--fuel-scale",
    min=0.01,
    max=100.0,
    help="Fuel-map factor (e.g. the one `--all` fits), 0.01..100 (inf and nan are usage errors).",
)


def forecast_cmd(
    condition: str = _CONDITION_OPTION,
    mode: DriverMode = _MODE_OPTION,
    preset: Optional[str] = _PRESET_OPTION,
    vehicle: Optional[Path] = _VEHICLE_OPTION,
    schedule: Optional[Path] = _SCHEDULE_OPTION,
    processed: Path = PROCESSED,
    campaign: Optional[str] = CAMPAIGN,
    version: str = MAP_VERSION,
    method: LookupMethod = _METHOD_OPTION,
    all_: bool = _ALL_OPTION,
    calibrate: bool = _CALIBRATE_OPTION,
    calibrate_on: Optional[str] = _CALIBRATE_ON_OPTION,
    drum: Optional[Path] = _DRUM_OPTION,
    out: Path = _OUT_OPTION,
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write the time-series plot (PNG)."),
    fuel_scale: float = _FUEL_SCALE_OPTION,
    as_json: bool = _JSON_OPTION,
) -> None:
    """Forecast fuel consumption [L/100 km] with the forward driveline model and a map artefact.

    Every forecast states a central 95 % interval with its parts (the model's own error, the
    map's, the operation outside the measured map; docs/validation.md) and refuses a cycle the
    car cannot follow or one without distance (exit 1)."""
    if condition.strip().lower().endswith(".csv"):
        require_path(Path(condition.strip()), "cycle file")
    vehicle = _drum_vehicle(drum, vehicle, preset)
    if not all_:  # --all writes nothing
        require_output_location(out, "the forecast")
    art, look, dl, parts = _load(processed, campaign, version, method.value, preset, vehicle, schedule, mode.value)
    dl, src = _calibrated(dl, fuel_scale, art, method.value)
    if all_:
        if calibrate_on is not None and not calibrate:
            fail("--calibrate-on names the condition --calibrate fits on: not with --no-calibrate", 2)
        _forecast_all(art, look, dl, parts, calibrate, vehicle if drum is None else None, src, as_json, calibrate_on)
        return
    from benchkit.sim.forecast_output import calibrated_text, print_forecast
    from benchkit.sim.forecast_stage import ForecastRequest, single_forecast

    req = ForecastRequest(
        condition, mode.value, method.value, out, plots, preset, vehicle, schedule, fuel_scale, calibrate_on, drum
    )
    try:
        f, summary, folder = single_forecast(art, look, dl, parts, src, req)
    except (InputError, ValueError) as exc:
        fail(exc)
    print_forecast(f, summary, dl, condition, mode.value, art, method.value, as_json)
    if "calibrated" in summary:
        result(calibrated_text(summary["calibrated"]), as_json)
    err(f"  wrote {folder}/series.parquet, forecast.json" + (", series.png" if plots else ""))
    if as_json:
        emit_json(summary)


def _load(processed: Path, campaign, version: str, method: str, preset, vehicle, schedule, mode: str):
    """(artefact, its mean/lower/upper lookups, the driveline, the map's parts); bad input -> exit 1."""
    from benchkit.maps.artefact import load_lookups
    from benchkit.sim.build import build_driveline
    from benchkit.sim.driver import get_driver
    from benchkit.sim.map_error import load_map_parts

    try:
        get_driver(mode)
        art, look = load_lookups(processed, campaign, version, method)
        dl = build_driveline(preset, vehicle, look["mean"].torque_loss_nm, schedule)
        parts = load_map_parts(processed, art)
    except (InputError, ValueError) as exc:
        fail(exc)
    return art, look, dl, parts


def _calibrated(dl, fuel_scale: float, art, method: str):
    """The driveline with ``--fuel-scale`` applied, and the forecast's ``source`` record."""
    from benchkit.sim.forecast import with_fuel_scale

    if fuel_scale != 1.0:
        dl = with_fuel_scale(dl, fuel_scale)
    return dl, {
        "campaign": art.maps.campaign,
        "map_version": art.version,
        "map_content_sha256": art.manifest.get("content_sha256"),
        "method": method,
        "vehicle": dl.name,
        "schedule": dl.schedule.source,
        "fuel_scale": fuel_scale,
    }


def _drum_vehicle(drum, vehicle, preset):
    """The vehicle.json of ``--drum`` (its folder's), or ``--vehicle``; both, or a preset with it: exit 2."""
    if drum is None:
        return vehicle
    require_path(drum, "drum folder")
    if vehicle is not None or preset is not None:
        fail("--drum gives the car (its vehicle.json): not with --vehicle or --preset", 2)
    return drum / "vehicle.json"


def _forecast_all(art, look, dl, parts, calibrate: bool, vehicle, src: dict, as_json: bool, on_text=None) -> None:
    """``--all``: the paper's Tables 4 and 5, only for the paper's car with the paper's sample CVT."""
    from benchkit.sim.calibrated_forecast import paper_measured, parse_condition
    from benchkit.sim.forecast import CALIBRATE_ON, PAPER_CAMPAIGN, paper_table
    from benchkit.sim.forecast_output import table_text

    if vehicle is not None or not str(dl.notes.get("preset", "")).startswith("paper-car"):
        fail("--all compares with the paper's drum tests of the paper's car: use a paper-car preset, not --vehicle")
    if art.maps.campaign != PAPER_CAMPAIGN:
        fail(
            f"--all compares with the paper's drum tests, whose CVT is the paper's; campaign {art.maps.campaign} "
            f"is another transmission. Run it with the sample campaign's map: --campaign {PAPER_CAMPAIGN}"
        )
    try:
        table = paper_table(
            dl,
            look["lower"].torque_loss_nm,
            look["upper"].torque_loss_nm,
            calibrate_on=(parse_condition(on_text, paper_measured()) if on_text else CALIBRATE_ON)
            if calibrate
            else None,
            map_parts=parts,
        )
    except (InputError, ValueError) as exc:
        fail(exc)
    result(table_text(table), as_json)
    if as_json:
        emit_json({**table, "source": src})


def compare_cmd(
    condition: str = typer.Argument("nedc", help="Cycle name (nedc, hwfet, const<v>, ...) or a CSV."),
    processed: Path = PROCESSED,
    campaign: Optional[str] = CAMPAIGN,
    version: str = MAP_VERSION,
    against_campaign: Optional[str] = typer.Option(
        None, "--against-campaign", help="Campaign of the second map (default: the first one's)."
    ),
    against_version: str = typer.Option("latest", "--against-version", help="Version of the second map."),
    mode: DriverMode = _MODE_OPTION,
    preset: Optional[str] = _PRESET_OPTION,
    vehicle: Optional[Path] = _VEHICLE_OPTION,
    schedule: Optional[Path] = _SCHEDULE_OPTION,
    method: LookupMethod = _METHOD_OPTION,
    as_json: bool = _JSON_OPTION,
) -> None:
    """Forecast one car on one condition with two CVT maps: each forecast with its 95 % interval,
    and the difference (second minus first) with the interval of the difference, in which the
    car and engine model's common error cancels (docs/validation.md)."""
    from benchkit.sim.forecast import forecast
    from benchkit.sim.forecast_output import comparison, print_comparison

    if condition.strip().lower().endswith(".csv"):
        require_path(Path(condition.strip()), "cycle file")
    art_a, look_a, dl_a, parts_a = _load(
        processed, campaign, version, method.value, preset, vehicle, schedule, mode.value
    )
    b_campaign = against_campaign or art_a.maps.campaign
    art_b, look_b, dl_b, parts_b = _load(
        processed, b_campaign, against_version, method.value, preset, vehicle, schedule, mode.value
    )
    same = art_a.maps.campaign == art_b.maps.campaign
    if same and art_a.version == art_b.version:
        fail(InputError(art_a.path, "both maps are the same version: give --map-version or --against-version"), 2)
    try:
        fa, fb = (
            forecast(dl, condition, mode.value, lk["lower"].torque_loss_nm, lk["upper"].torque_loss_nm, map_parts=p)
            for dl, lk, p in ((dl_a, look_a, parts_a), (dl_b, look_b, parts_b))
        )
    except (InputError, ValueError) as exc:
        fail(exc)
    doc = comparison(fa, fb, art_a, art_b, same)
    print_comparison(doc, condition, mode.value, dl_a.name, as_json)
    if as_json:
        emit_json(doc)


def variogram_cmd(
    preset: Optional[str] = _PRESET_OPTION,
    vehicle: Optional[Path] = _VEHICLE_OPTION,
    processed: Path = PROCESSED,
    campaign: Optional[str] = CAMPAIGN,
    version: str = MAP_VERSION,
    out: Path = typer.Option(
        Path("processed/variogram.csv"), "--out", help="CSV to write (the contract's cvt_schedule format)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the table as one JSON object on stdout."),
) -> None:
    """Generate the optimal economic variogram (target CVT input speed over speed and throttle)."""
    from benchkit.io.atomic import atomic_write_text
    from benchkit.maps.artefact import load_lookups
    from benchkit.sim.build import build_driveline

    try:
        art, look = load_lookups(processed, campaign, version, "piecewise")
        dl = build_driveline(preset, vehicle, look["mean"].torque_loss_nm, None)
    except (InputError, ValueError) as exc:
        fail(exc)
    df = dl.schedule.to_frame()
    atomic_write_text(out, df.to_csv(index=False))
    err(
        f"wrote {out}: {len(dl.schedule.vehicle_speeds_kmh)} speeds x {len(dl.schedule.throttles_pct)} throttles "
        f"for {dl.name} with map {art.maps.campaign} {art.version}"
    )
    result(
        "target CVT input speed [r/min] by vehicle speed [km/h] (rows, every 4th) and throttle [%] (columns)\n"
        + df.pivot(index="vehicle_speed_kmh", columns="throttle_pct", values="input_speed_rpm")
        .iloc[::4]
        .round(0)
        .to_string(),
        as_json,
    )
    if as_json:
        emit_json(
            {
                "vehicle": dl.name,
                "campaign": art.maps.campaign,
                "map_version": art.version,
                "path": str(out),
                "rows": json.loads(df.to_json(orient="records")),
            }
        )
