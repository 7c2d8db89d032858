"""The forecasts' sections: the table beside the paper's drum values, uncalibrated and calibrated
columns named so, and the time series of each forecast (from its ``series.parquet``; the report
never runs the simulator)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from benchkit.io.errors import InputError
from benchkit.io.parquet import read_parquet
from benchkit.pipeline.report.html import esc, fig_img, files, section, table
from benchkit.sim.forecast import CALIBRATE_ON, PAPER_CAMPAIGN, paper_drum_l_per_100km

#: the paper-car preset's engines (``benchkit.sim.presets``), for the table's caption
ENGINE_TEXT = {
    "scaled-map": "the Saturn 1.9 L map scaled to 249 kW",
    "engine-model-saturn": "benchkit's engine model of a 3.5 L V6, the Saturn map's coefficients",
    "engine-model": "benchkit's engine model of a 3.5 L V6, indicated efficiency fitted on the EPA fleet",
}
#: time-series plots per campaign (the first conditions in name order)
MAX_SERIES_PLOTS = 3


def read_forecasts(processed: Path, campaign: str) -> list[tuple[Path, dict]]:
    """``(folder, forecast.json)`` of every pipeline forecast of ``campaign``'s newest map version
    that has any (``processed/pipeline/forecasts/<campaign>/<version>/``), by preset and condition."""
    root = processed / "pipeline" / "forecasts" / campaign
    versions = sorted(
        (p for p in root.glob("v*") if list(p.glob("*/*/forecast.json"))), key=lambda p: (len(p.name), p.name)
    )
    found = sorted(versions[-1].glob("*/*/forecast.json")) if versions else []
    return [(f.parent, json.loads(f.read_text())) for f in found]


def uncalibrated(d: dict) -> float:
    """The forecast with fuel-map factor 1 [L/100 km] (a forecast run with a factor is divided by it)."""
    return d["l_per_100km"] / (d.get("calibration") or {}).get("fuel_scale", 1.0)


def calibration_factor(forecasts: list[dict]) -> float | None:
    """The one fuel-map factor ``benchkit forecast --all`` fits, drum / forecast on ``CALIBRATE_ON``,
    from this run's forecast of that condition (None when the run has none). Fuel is the fuel map
    integrated along the run and nothing else depends on it, so a forecast with factor k is the
    uncalibrated one times k (``tests/pipeline/test_report.py`` checks this)."""
    drum = paper_drum_l_per_100km(*CALIBRATE_ON)
    on = [d for d in forecasts if (d["condition"], d["mode"]) == CALIBRATE_ON]
    return drum / uncalibrated(on[0]) if on and drum else None


def _pct(value: float, ref: float | None) -> str:
    return f"{100 * (value - ref) / ref:+.1f} %" if ref else ""


#: the forecast table's columns (:func:`forecast_rows`)
FORECAST_COLUMNS = (
    "condition",
    "mode",
    "uncalibrated L/100 km",
    "bound maps",
    "95 % interval",
    "interval parts",
    "off the map (energy)",
    "paper's drum",
    "uncalibrated error",
    "calibrated L/100 km",
    "calibrated error",
    "map",
    "trace ok",
)


def forecast_rows(docs: list[dict], preset: str, campaign: str) -> tuple[float | None, list[list[str]]]:
    """The calibration factor (None without one) and the table's rows (:data:`FORECAST_COLUMNS`),
    each figure formatted from its ``forecast.json`` here and nowhere else."""
    # the drum values are of the paper's car with the paper's CVT: the sample campaign's map only
    paper = preset.startswith("paper-car") and campaign == PAPER_CAMPAIGN
    k = calibration_factor(docs) if paper else None
    rows = []
    for d in docs:
        u = uncalibrated(d)
        drum = paper_drum_l_per_100km(d["condition"], d["mode"]) if paper else None
        lo, hi = d["l_per_100km_range"]
        iv = d.get("interval_95_l_per_100km")
        model = (d.get("interval_parts") or {}).get("model") or {}
        here = (d["condition"], d["mode"]) == CALIBRATE_ON
        rows.append(
            [
                d["condition"],
                d["mode"],
                f"{u:.3f}",
                f"{lo:.3f} .. {hi:.3f}",
                f"{iv[0]:.3f} .. {iv[1]:.3f}" if iv else "none",
                _parts(d, model),
                f"{d['outside_map_energy_pct']:.1f} %" if d.get("outside_map_energy_pct") is not None else "",
                f"{drum:.2f}" if drum else "",
                _pct(u, drum),
                f"{k * u:.3f}" if k else "",
                (_pct(k * u, drum) + (" (fitted here)" if here else "")) if k else "",
                d["map_version"],
                "yes" if d["trace"]["within_tolerance"] else "no",
            ]
        )
    return k, rows


def forecast_table(rep: Path, campaign: str, preset: str, found: list[tuple[Path, dict]]) -> str:
    """The table of one campaign's forecasts with one preset: uncalibrated, bound maps, calibrated.

    Parameters
    ----------
    rep : Path
        The report's folder.
    campaign : str
        The campaign whose map the forecasts used.
    preset : str
        The car preset.
    found : list of (Path, dict)
        The forecasts' folders and ``forecast.json`` records (:func:`read_forecasts`).

    Returns
    -------
    str
        The table's HTML with its caption [L/100 km].
    """
    docs = [d for _, d in found]
    paper = preset.startswith("paper-car") and campaign == PAPER_CAMPAIGN
    k, rows = forecast_rows(docs, preset, campaign)
    cal = f"calibrated, factor {k:.4f} on {' '.join(CALIBRATE_ON)}" if k else "calibrated"
    engine = docs[0].get("engine_option") or "scaled-map"
    caption = (
        f"Campaign {esc(campaign)}; preset <code>{esc(preset)}</code>, engine <code>{esc(engine)}</code> "
        f"({esc(ENGINE_TEXT.get(engine, engine))}). <b>Uncalibrated</b>: benchkit's forecast as run, "
        "fuel-map factor 1; <i>bound maps</i>: the same with the lower and upper loss maps. "
    )
    if paper:
        caption += (
            "<b>Paper's drum</b>: the paper's Table 4-5 measurements of the paper's car (mean of two drum "
            "tests), not a drum folder of this run. "
        )
    caption += (
        f"<b>Calibrated</b>: the uncalibrated forecast times the one fuel-map factor fitted so that "
        f"{' '.join(CALIBRATE_ON)} matches the paper's drum (as <code>benchkit forecast --all</code>). "
        if k
        else f"<b>Calibrated</b>: none (this run has no {' '.join(CALIBRATE_ON)} forecast to fit the "
        "fuel-map factor on). "
    )
    caption += (
        "<b>95 % interval</b>: of the uncalibrated forecast, from its parts: the car and engine model's "
        "own error (EPA cars held out), the map's uncertainty and its extrapolation off the measured grid "
        "(docs/validation.md); <i>off the map</i>: the share of the CVT input energy outside the grid. "
        "Errors: (forecast - drum) / drum."
    )
    head = [f"{cal} L/100 km" if c == "calibrated L/100 km" else c for c in FORECAST_COLUMNS]
    return table(head, rows, 2, caption)


def _parts(d: dict, model: dict) -> str:
    """The interval's parts in one cell: model bounds, map and off-map half-widths [%]."""
    p = d.get("interval_parts") or {}
    if not model:
        return esc(p.get("note", ""))
    return (
        f"model {model['lo_pct']:+.1f} .. {model['hi_pct']:+.1f} %, map +-{p['map']['half_width_pct']:.2f} %, "
        f"off-map +-{p['off_map']['half_width_pct']:.2f} %"
    )


def forecasts_section(processed: Path, campaigns: list[str], rep: Path) -> str:
    """The ``forecasts`` section: a :func:`forecast_table` per campaign and preset, with the files
    (arguments: ``benchkit.pipeline.report``)."""
    body = []
    for c in campaigns:
        found = read_forecasts(processed, c)
        for preset in sorted({d["preset"] for _, d in found}):
            mine = [(f, d) for f, d in found if d["preset"] == preset]
            body.append(forecast_table(rep, c, preset, mine))
            body.append(files(rep, [f / "forecast.json" for f, _ in mine] + [f / "series.parquet" for f, _ in mine]))
    return section("forecasts", "Forecasts", body or ["<p class='muted'>No forecast run yet.</p>"])


def plot_series(series, title: str) -> str:
    """Trace against achieved speed, engine speed, CVT ratio and fuel rate over time (embedded PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = series["time_s"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    ax[0].plot(t, series["target_speed_kmh"], "k--", lw=0.8, label="speed trace")
    ax[0].plot(t, series["vehicle_speed_kmh"], lw=1.0, label="achieved")
    ax[0].set_ylabel("vehicle speed [km/h]")
    ax[0].legend(loc="upper left", fontsize=8)
    for a, col, label in (
        (ax[1], "engine_speed_rpm", "engine speed [r/min]"),
        (ax[2], "ratio", "CVT ratio i [-]"),
        (ax[3], "fuel_rate_lph", "fuel rate [L/h]"),
    ):
        a.plot(t, series[col], lw=0.8)
        a.set_ylabel(label)
    for a in ax:  # from 0 to 8 % above the largest value, without an offset: a constant-speed
        # run's ripple is not blown up into a curve, nor is its line left on the frame
        top = max(float(np.nanmax(ln.get_ydata())) for ln in a.get_lines())
        a.set_ylim(0, 1.08 * top if top > 0 else 1.0)
        a.ticklabel_format(axis="y", useOffset=False)
    ax[3].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig_img(fig, title)


def timeseries_section(processed: Path, campaigns: list[str], rep: Path) -> str:
    """The ``timeseries`` section: :func:`plot_series` of at most ``MAX_SERIES_PLOTS`` forecasts per
    campaign (arguments: ``benchkit.pipeline.report``); a damaged ``series.parquet`` is named,
    not plotted."""
    body = []
    for c in campaigns:
        for folder, d in read_forecasts(processed, c)[:MAX_SERIES_PLOTS]:
            path = folder / "series.parquet"
            if not path.is_file():
                continue
            cols = ["time_s", "target_speed_kmh", "vehicle_speed_kmh", "engine_speed_rpm", "ratio", "fuel_rate_lph"]
            try:  # page checksums verified: a damaged file is named, never plotted
                series = read_parquet(path, if_broken="run the forecast again")[cols]
            except InputError as e:
                body.append(f"<p class='bad'>{esc(str(e))}</p>")
                continue
            body.append(
                plot_series(
                    series,
                    f"{c}, {d['preset']}: {d['condition']} ({d['mode']}), {uncalibrated(d):.2f} L/100 km uncalibrated",
                )
            )
            body.append(files(rep, [path, folder / "forecast.json"]))
    return section("timeseries", "Forecast time series", body or ["<p class='muted'>No forecast series.</p>"])
