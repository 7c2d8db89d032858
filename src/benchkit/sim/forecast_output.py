"""What ``benchkit forecast`` and ``benchkit compare`` print and write (the commands are in
:mod:`benchkit.sim.cli`)."""

from __future__ import annotations

from pathlib import Path

from benchkit.cli_output import err, result


def write_forecast(f, dl, folder: Path, condition: str, mode: str, plots: bool) -> dict:
    """The time series (and its plot) of a forecast; its summary with where they went."""
    from benchkit.io.atomic import atomic_write_parquet

    r = f.result
    atomic_write_parquet(folder / "series.parquet", r.series)
    summary = {**f.summary(), "series": str(folder / "series.parquet")}
    if plots:
        from benchkit.sim.plots import plot_series

        title = f"{dl.name}: {condition} ({mode}), {r.l_per_100km:.2f} L/100 km"
        summary["plot"] = str(plot_series(r.series, title, folder / "series.png"))
    return summary


def print_forecast(f, summary: dict, dl, condition: str, mode: str, art, method: str, as_json: bool) -> None:
    """The forecast for people: the figure, its interval and parts, the phases, the trace."""
    from benchkit.sim.interval import text
    from benchkit.sim.offmap import NOTE_ABOVE_PCT

    r, fuel_scale, measured = f.result, summary["calibration"]["fuel_scale"], summary["measured"]
    result(
        f"{dl.name} on {condition} ({mode}), map {art.maps.campaign} {art.version} ({method}): "
        f"{r.l_per_100km:.3f} L/100 km (bound maps: {f.l_per_100km_low:.3f} .. {f.l_per_100km_high:.3f})",
        as_json,
    )
    result(f"  {text(r.l_per_100km, f.interval())}", as_json)
    cal = f"calibrated: fuel-map factor {fuel_scale:g}" if fuel_scale != 1.0 else "uncalibrated (fuel-map factor 1)"
    if measured is not None:
        result(
            f"  measured on the paper's drum: {measured['l_per_100km']:.2f} L/100 km; forecast "
            f"{100 * (r.l_per_100km - measured['l_per_100km']) / measured['l_per_100km']:+.1f} %, {cal}",
            as_json,
        )
    else:
        result(f"  {cal}; no measurement of this car and condition bundled", as_json)
    for name, v in r.phases.items():
        b = f.interval(name)["interval_95_l_per_100km"]
        iv = f", 95 % interval {b[0]:.3f} .. {b[1]:.3f}" if b else ""
        result(f"  {name}: {v:.3f} L/100 km ({f.phases_low[name]:.3f} .. {f.phases_high[name]:.3f}{iv})", as_json)
    e, t = summary["outside_map_energy_pct"], summary["outside_map_time_pct"]
    sides = ", ".join(
        f"{k.replace('_', ' ')} {v['energy_pct']:.1f} %"
        for k, v in summary["outside_map_by_side"].items()
        if v["time_pct"]
    )
    result(f"  outside the measured map: {e:.1f} % of the CVT input energy, {t:.1f} % of the driving time", as_json)
    if e > NOTE_ABOVE_PCT:
        err(
            f"note: {e:.1f} % of the CVT input energy is at operating points outside the measured map ({sides}): "
            f"the loss there is extrapolated; the interval is widened by "
            f"+-{f.interval()['interval_parts']['off_map']['half_width_pct']:.2f} % for it"
        )
    tr = r.trace
    result(
        f"  trace: max deviation {tr['max_abs_deviation_kmh']:.2f} km/h, {tr['seconds_outside_tolerance']:.1f} s "
        f"outside +-2 km/h / +-1 s; energy audit closes to {100 * r.audit_residual:+.3f} %",
        as_json,
    )


def calibrated_text(c: dict) -> str:
    """The calibrated forecast (``forecast --calibrate-on``) for people, beside the uncalibrated one."""
    from benchkit.sim.interval import text

    on = " ".join(c["calibrated_on"])
    lines = [
        f"  calibrated on {on} ({c['parameter_description']} {c['factor']:.4f} from its measured "
        f"{c['measured_on_l_per_100km']:.3f} L/100 km; {c['measured_source']}): {c['l_per_100km']:.3f} L/100 km "
        f"(uncalibrated {c['uncalibrated_l_per_100km']:.3f})",
        f"    {text(c['l_per_100km'], c)}",
    ]
    if c.get("measured_l_per_100km") is not None:
        m = c["measured_l_per_100km"]
        lines.append(f"    measured {m:.3f} L/100 km: calibrated forecast {100 * (c['l_per_100km'] - m) / m:+.1f} %")
    return "\n".join(lines)


def paper_drum(dl, condition: str, mode: str, vehicle, campaign: str) -> dict | None:
    """The paper's drum measurement (Tables 4-5) of this condition: only for a paper-car preset
    run with the paper's sample campaign's map (another map is another transmission)."""
    from benchkit.sim.forecast import PAPER_CAMPAIGN, PAPER_TABLE

    if vehicle is not None or campaign != PAPER_CAMPAIGN:
        return None
    if not str(dl.notes.get("preset", dl.name)).startswith("paper-car"):
        return None
    for cond, m, phase, drum, _ in PAPER_TABLE:
        if cond == condition and m == mode and phase is None:
            return {"source": "the paper's drum test (Tables 4-5), mean of 2", "l_per_100km": drum}
    return None


def table_text(t: dict) -> str:
    """``forecast --all``'s table: drum, the paper's simulation, benchkit with its bound maps and
    its 95 % interval (model part in brackets), whether the drum lies inside, both errors."""
    lines = [
        f"{'condition':<10} {'mode':<7} {'drum':>6} {'paper':>7} {'err%':>6} {'benchkit':>9} {'range':>15} "
        f"{'95 % interval':>15} {'model part %':>14} {'in':>3} {'err%':>6}"
    ]
    for r in t["rows"]:
        lo, hi = r["benchkit_range_l_per_100km"]
        iv = r["interval_95_l_per_100km"]
        m = r["interval_parts"].get("model") or {}
        ivt = f"{iv[0]:>7.3f}..{iv[1]:<7.3f}" if iv else f"{'none':>15}"
        mt = f"{m['lo_pct']:+6.1f}..{m['hi_pct']:+.1f}" if m else ""
        inside = {True: "yes", False: "no", None: "-"}[r["inside_interval_95"]]
        mark = "  <- calibrated here" if r["calibrated_here"] else ""
        lines.append(
            f"{r['condition']:<10} {r['mode']:<7} {r['drum_l_per_100km']:>6.2f} {r['paper_sim_l_per_100km']:>7.3f} "
            f"{r['paper_error_pct']:>6.2f} {r['benchkit_l_per_100km']:>9.3f} {lo:>7.3f}..{hi:<7.3f} "
            f"{ivt} {mt:>14} {inside:>3} {r['benchkit_error_pct']:>6.2f}{mark}"
        )
    cal = (
        f"one scalar calibrated: fuel-map factor {t['fuel_scale']:.4f} fitted on {' '.join(t['calibrated_on'])}"
        if t["calibrated_on"]
        else "nothing calibrated"
    )
    lines.append(
        f"{cal}; error on the other conditions: max {t['max_error_pct_uncalibrated_conditions']:.2f} %, "
        f"mean {t['mean_error_pct_uncalibrated_conditions']:.2f} %"
    )
    source = (t["rows"][0]["interval_parts"].get("model") or {}).get("source", "none")
    lines.append(
        f"drum inside its 95 % interval: {t['inside_interval_95']} of {t['conditions_scored']} (the conditions not "
        f"calibrated on), mean half-width "
        f"{t['mean_half_width_95_pct']:.1f} %; model part: {source}"
    )
    return "\n".join(lines)


def comparison(fa, fb, art_a, art_b, same: bool) -> dict:
    """The record of ``benchkit compare``: two forecasts of one car with two maps, and their difference.

    Parameters
    ----------
    fa, fb : benchkit.sim.forecast.Forecast
        The forecasts with the first and the second map (``benchkit.sim.forecast.forecast``).
    art_a, art_b : benchkit.maps.artefact.MapArtefact
        The two map artefacts.
    same : bool
        Both maps are of one campaign (their map parts of the interval cancel in the difference).

    Returns
    -------
    dict
        ``a`` and ``b`` (campaign, version, L/100 km with its 95 % interval, share outside the map
        [%]), the difference b - a [L/100 km] with its interval, and the same per phase.
    """
    from benchkit.sim.compare import compare_scope

    def one(f, art) -> dict:
        return {
            "campaign": art.maps.campaign,
            "map_version": art.version,
            "map_content_sha256": art.manifest.get("content_sha256"),
            "l_per_100km": f.result.l_per_100km,
            **f.interval(),
            "outside_map_energy_pct": f.scopes["cycle"]["outside_map_energy_pct"],
            "outside_map_time_pct": f.scopes["cycle"]["outside_map_time_pct"],
        }

    return {
        "condition": fa.result.condition,
        "mode": fa.result.mode,
        "a": one(fa, art_a),
        "b": one(fb, art_b),
        "maps_of_one_campaign": same,
        **compare_scope(fa, fb, "cycle", same),
        "phases": {k: compare_scope(fa, fb, k, same) for k in fa.scopes if k != "cycle" and k in fb.scopes},
    }


def print_comparison(doc: dict, condition: str, mode: str, car: str, as_json: bool) -> None:
    """Print a :func:`comparison` record: each forecast, then the difference b - a and its phases.

    Parameters
    ----------
    doc : dict
        The record of :func:`comparison`.
    condition : str
        The cycle or constant speed.
    mode : str
        The driver model.
    car : str
        The car's name.
    as_json : bool
        With ``--json``: the text goes to stderr (``benchkit.cli_output.result``).
    """
    for key in ("a", "b"):
        d = doc[key]
        b = d["interval_95_l_per_100km"]
        iv = f", 95 % interval {b[0]:.3f} .. {b[1]:.3f}" if b else ", no interval"
        result(
            f"{key}: {car} on {condition} ({mode}), map {d['campaign']} {d['map_version']}: "
            f"{d['l_per_100km']:.3f} L/100 km{iv}",
            as_json,
        )
    iv = doc["difference_interval_95_l_per_100km"]
    rng = f", 95 % interval {iv[0]:+.3f} .. {iv[1]:+.3f}" if iv else ", no interval (no model part)"
    corr = (
        "one campaign: the map parts cancel" if doc["maps_of_one_campaign"] else "two campaigns: map parts independent"
    )
    result(
        f"b - a: {doc['difference_l_per_100km']:+.3f} L/100 km ({doc['difference_pct']:+.2f} %){rng} ({corr})",
        as_json,
    )
    for name, p in doc["phases"].items():
        iv = p["difference_interval_95_l_per_100km"]
        rng = f" ({iv[0]:+.3f} .. {iv[1]:+.3f})" if iv else ""
        result(f"  {name}: {p['difference_l_per_100km']:+.3f} L/100 km{rng}", as_json)
