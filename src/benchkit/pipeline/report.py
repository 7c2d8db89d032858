"""One self-contained HTML report of the processed root (PNG plots embedded as data URIs).

Sections: campaigns (points, runs excluded and why, quality flags), their map plots (the
paper's Figures 4-6 with bounds), forecasts per condition beside the paper's drum tests where
the condition is one of them, and provenance (benchkit version, artefact versions and hashes,
the last run's summary), and the diagnosis of each drum folder with its evidence and gain.
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from pathlib import Path

from benchkit import __version__
from benchkit.io.atomic import atomic_write_text
from benchkit.sim.forecast import PAPER_TABLE

CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f3f3f3}td.l,th.l{text-align:left}img{max-width:100%;border:1px solid #eee;margin:.4em 0}
.muted{color:#777;font-size:.9em}.bad{color:#a00}code{background:#f5f5f5;padding:0 .2em}"""


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{data}">'


def _table(head: list[str], rows: list[list], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{html.escape(h)}</th>' for i, h in enumerate(head))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{html.escape(str(c))}</td>'
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def build_report(processed: str | Path) -> Path:
    """Write ``<processed>/report/index.html`` from what is under ``processed``; returns its path."""
    from benchkit.maps.artefact import list_versions, maps_dir, read_artefact
    from benchkit.maps.plots import write_figures

    processed = Path(processed)
    parts = [f"<h1>benchkit report</h1><p class='muted'>benchkit {__version__}; processed root "
             f"<code>{html.escape(str(processed))}</code></p>"]
    last = processed / "pipeline" / "last.json"
    run = json.loads(last.read_text()) if last.is_file() else {}
    if run:
        parts.append("<h2>Last run</h2>" + _table(["what", "value"], [
            ["started (UTC)", run["started_utc"]], ["reduced", ", ".join(run["reduced"]) or "none"],
            ["up to date", ", ".join(run["skipped"]) or "none"],
            ["maps written", ", ".join(f"{m['campaign']} {m['version']}" for m in run["maps_written"]) or "none"],
            ["forecasts run", len(run["forecasts_run"])], ["errors", len(run["errors"])], ["seconds", f"{run['seconds']:.1f}"]], 2))
        if run["errors"]:
            parts.append("<ul>" + "".join(f"<li class='bad'>{html.escape(e)}</li>" for e in run["errors"]) + "</ul>")
    drum = {(c, m): d for c, m, ph, d, _ in PAPER_TABLE if ph is None}
    campaigns = sorted(p.name for p in processed.iterdir() if (p / "reduction.json").is_file()) if processed.is_dir() else []
    for c in campaigns:
        red = json.loads((processed / c / "reduction.json").read_text())
        s = red.get("summary", {})
        parts.append(f"<h2>Campaign {html.escape(c)}</h2>")
        parts.append(_table(["what", "value"], [
            ["points", s.get("n_points")], ["runs used / excluded", f"{s.get('n_used')} / {s.get('n_excluded')}"],
            ["output-equipment loss from", s.get("output_equipment_source")],
            ["point flags", ", ".join(f"{k} {v}" for k, v in (s.get("flag_counts") or {}).items()) or "none"],
            ["raw inputs sha256", red.get("raw_sha256", "")[:16]], ["settings sha256", red.get("settings_sha256", "")[:16]]], 2))
        if red.get("excluded"):
            parts.append("<p>Excluded runs:</p>" + _table(["file", "reason"], [[e["file"], e["reason"]] for e in red["excluded"][:50]], 2))
        versions = list_versions(maps_dir(processed, c))
        if versions:
            art = read_artefact(maps_dir(processed, c))
            m = art.maps
            parts.append(f"<p>Map {art.version} (content {art.manifest['content_sha256'][:16]}), versions: "
                         f"{', '.join(versions)}</p>")
            with tempfile.TemporaryDirectory() as tmp:
                band = int(abs(m.speeds_rpm - 2000).argmin())
                figs = write_figures(m, tmp, band_index=band, loss_ratio_index=0,
                                     eta_ratio_index=int(abs(m.ratios - 0.7).argmin()))
                parts += [_img(Path(f)) for f in figs]
        fc_root = processed / "forecasts" / c
        rows = []
        for f in sorted(fc_root.glob("*/*/forecast.json")) if fc_root.is_dir() else []:
            d = json.loads(f.read_text())
            meas = drum.get((d["condition"], d["mode"]))
            lo, hi = d["l_per_100km_range"]
            rows.append([d["preset"], d["condition"], d["mode"], f"{d['l_per_100km']:.3f}", f"{lo:.3f} .. {hi:.3f}",
                         f"{meas:.2f}" if meas else "", f"{100 * (d['l_per_100km'] - meas) / meas:+.1f} %" if meas else "",
                         d["map_version"], "yes" if d["trace"]["within_tolerance"] else "no"])
        if rows:
            parts.append("<p>Forecasts (uncalibrated; drum = the paper's Tables 4-5 for its car):</p>" + _table(
                ["car", "condition", "mode", "L/100 km", "bound maps", "drum", "error", "map", "trace ok"], rows, 3))
    parts.append("<h2>Diagnosis</h2>")
    diag = sorted((processed / "diagnosis").glob("*/diagnosis.json")) if (processed / "diagnosis").is_dir() else []
    if not diag:
        parts.append("<p class='muted'>No drum folder diagnosed (<code>benchkit pipeline --drums DIR</code>).</p>")
    for f in diag:
        d = json.loads(f.read_text())
        parts.append(f"<h3>{html.escape(f.parent.name)}: cause <code>{html.escape(d['cause'])}</code></h3>"
                     f"<p>{html.escape(d['evidence'])}</p><p>Extension: {html.escape(d['extension'] or 'none')}. "
                     f"Held-out max |error|: baseline {d['baseline_max_abs_error_pct']:.2f} %, extended "
                     f"{d['extended_max_abs_error_pct']:.2f} %.</p>")
        parts.append(_table(["condition", "mode", "held out", "measured", "baseline", "extended"], [
            [c["condition"], c["mode"], "yes" if c["held_out"] else "", f"{c['measured_l_per_100km']:.3f}",
             f"{c['forecast_l_per_100km']:.3f}", f"{c['extended_l_per_100km']:.3f}"] for c in d["conditions"]], 3))
        parts.append(_table(["cause", "Holm p", "share of fuel [%]", "significant", "material", "eligible", "selected"], [
            [t["cause"], f"{t['p_holm']:.2g}", f"{t['share_pct']:+.2f}", "yes" if t["significant"] else "",
             "yes" if t["material"] else "", "yes" if t.get("eligible") else "not eligible",
             "yes" if t.get("selected") else "not selected"] for t in d["tests"]], 1))
        for c in d.get("throttle_disagreements", []):
            parts.append(f"<p class='warn'>{html.escape(c['file'])}: the logged engine torque disagrees with Eq. 1 at "
                         f"the logged throttle by {c['median_abs_nm']:.1f} N·m (median; 90th percentile "
                         f"{c['p90_abs_nm']:.1f} N·m; limit {c['limit_nm']:.1f} N·m).</p>")
        for p in d.get("plots", []):
            if Path(p).is_file():
                parts.append(_img(Path(p)))
    doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>benchkit report</title><style>{CSS}</style>"
           f"</head><body>{''.join(parts)}</body></html>")
    return atomic_write_text(processed / "report" / "index.html", doc)
