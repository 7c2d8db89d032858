"""One self-contained HTML report of the processed root (PNG plots embedded as data URIs).

Sections, each an element with its id: ``last-run`` (the last pipeline run's summary),
``campaigns`` (points, runs excluded and why, quality flags), ``maps`` (the paper's Figures 4-6)
and ``bound-width`` (upper - lower bound per cell on its own scale), ``forecasts`` (uncalibrated
and calibrated columns beside the paper's drum values), ``timeseries`` (each forecast's speed,
engine speed, ratio and fuel rate over time), ``diagnosis`` (each drum folder, virtual ones named
so) and ``sweeps``. Each section links, by relative paths, to the files it was made from; the
report reads files only and runs no simulation.

A section is made by a function of this package's modules (``campaigns_section``,
``forecasts_section``, ...) that returns its HTML from the processed root ``processed`` [Path],
the report's folder ``rep`` [Path] (every file link is relative to it) and either the campaigns
shown ``campaigns`` [list of str] or the last pipeline run's summary ``run`` [dict]
(``pipeline/last.json``; empty when there is none).
"""

from __future__ import annotations

import json
from pathlib import Path

from benchkit import __version__
from benchkit.io.atomic import atomic_write_text
from benchkit.pipeline.report.campaigns import campaign_names, campaigns_section, maps_sections
from benchkit.pipeline.report.diagnosis import diagnosis_section
from benchkit.pipeline.report.forecasts import forecasts_section, timeseries_section
from benchkit.pipeline.report.html import CSS, esc, files, section, table
from benchkit.pipeline.report.sweeps import sweeps_section

#: the sections' ids, in the order they appear
SECTIONS = ("last-run", "campaigns", "maps", "bound-width", "forecasts", "timeseries", "diagnosis", "sweeps")


def _last_run(processed: Path, rep: Path, run: dict) -> str:
    if not run:
        return section("last-run", "Last run", ["<p class='muted'>No pipeline run recorded.</p>"])
    body = [
        table(
            ["what", "value"],
            [
                ["started (UTC)", run["started_utc"]],
                ["reduced", ", ".join(run["reduced"]) or "none"],
                ["up to date", ", ".join(run.get("reductions_skipped", [])) or "none"],
                ["maps written", ", ".join(f"{m['campaign']} {m['version']}" for m in run["maps_written"]) or "none"],
                ["forecasts run", len(run["forecasts_run"])],
                ["drum folders diagnosed", len(run.get("diagnosed", []))],
                ["sweeps run", len(run.get("sweeps_run", []))],
                ["errors", len(run["errors"])],
                ["seconds", f"{run['seconds']:.1f}"],
            ],
            2,
        )
    ]
    if "skipped" in run:  # an older benchkit's summary: named, never misread
        body.append(
            "<p class='warn'>last.json written by an older benchkit: key 'skipped' is now 'reductions_skipped'.</p>"
        )
    if run["errors"]:
        body.append("<ul>" + "".join(f"<li class='bad'>{esc(e)}</li>" for e in run["errors"]) + "</ul>")
    body.append(files(rep, [processed / "pipeline" / "last.json"]))
    return section("last-run", "Last run", body)


def build_report(processed: str | Path) -> Path:
    """Write ``<processed>/report/index.html`` from what is under ``processed``; returns its path."""
    processed = Path(processed)
    rep = processed / "report"
    last = processed / "pipeline" / "last.json"
    run = json.loads(last.read_text()) if last.is_file() else {}
    campaigns = campaign_names(processed)
    parts = [
        f"<h1>benchkit report</h1><p class='muted'>benchkit {__version__}; processed root "
        f"<code>{esc(str(processed))}</code></p>",
        _last_run(processed, rep, run),
        campaigns_section(processed, campaigns, rep),
        maps_sections(processed, campaigns, rep),
        forecasts_section(processed, campaigns, rep),
        timeseries_section(processed, campaigns, rep),
        diagnosis_section(processed, rep, run),
        sweeps_section(processed, rep, run),
    ]
    doc = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>benchkit report</title><style>{CSS}</style>"
        f"</head><body>{''.join(parts)}</body></html>"
    )
    return atomic_write_text(rep / "index.html", doc)


__all__ = ["SECTIONS", "build_report"]
