"""The diagnosis section: per drum folder its origin (virtual or a lab's), cause, evidence, the
per-condition errors, the cause table with eligibility and selection, the tests left out, and its
plots. The tables are :mod:`benchkit.diagnose.records`' (what ``benchkit diagnose`` prints)."""

from __future__ import annotations

import json
from pathlib import Path

from benchkit.pipeline.report.html import esc, files, img, section, table


def _origin(d: dict) -> str:
    info = d.get("drum_folder")
    if not info:
        return "<p class='muted'>Origin of the drum folder not recorded (diagnosed by an older benchkit).</p>"
    where = f"<code>{esc(info['path'])}</code>"
    if info.get("virtual"):
        return (
            f"<p class='warn'><b>Virtual drum folder</b> {where}: written by <code>benchkit sample-drum</code> "
            '(benchkit\'s independent virtual car, with hidden effects). Its "measured" values are simulated; '
            "they are not the paper's drum tests of the paper's car.</p>"
        )
    return f"<p>Drum folder {where}: measured data (no <code>virtual_truth.json</code> in it).</p>"


def _folder(f: Path, d: dict, rep: Path, stale: bool) -> list[str]:
    """One drum folder's part: what it is, the cause, and the tables of ``diagnose.records``
    (the same records ``benchkit diagnose`` prints)."""
    from benchkit.diagnose.records import OldDiagnosisError, summary_lines, tables

    head = f"<h3>{esc(f.parent.name)}: cause <code>{esc(str(d.get('cause')))}</code></h3>" + _origin(d)
    if stale:
        head += "<p class='warn'>Not among the drum folders of the last run: left from an earlier one.</p>"
    try:
        t = tables(d)
    except (OldDiagnosisError, KeyError) as exc:  # an older benchkit's file: named, never half shown
        return [head + f"<p class='bad'>{esc(f.name)}: {esc(str(exc))}</p>", files(rep, [f])]
    virtual = bool((d.get("drum_folder") or {}).get("virtual"))
    body = [head + "".join(f"<p>{esc(line)}</p>" for line in summary_lines(d))]
    measured = "measured (simulated by the virtual drum)" if virtual else "measured"
    cols, rows = t["conditions"]
    body.append(
        table(
            [measured if c == "measured" else c for c in cols],
            rows,
            3,
            "L/100 km of this drum folder's tests; baseline and extended: benchkit's forecasts of the folder's car.",
        )
    )
    body.append(table(list(t["causes"][0]), t["causes"][1], 1, "n/a: the filter does not apply to this cause."))
    if t["excluded"][1]:
        body.append(table(list(t["excluded"][0]), t["excluded"][1], 3, "Drum tests not diagnosed, and why."))
    plots = [f.parent / Path(p).name for p in d.get("plots", [])]  # beside diagnosis.json, wherever run from
    body += [img(p) for p in plots if p.is_file()]
    body.append(files(rep, [f, *plots, f.parent / "extensions"]))
    return body


def diagnosis_section(processed: Path, rep: Path, run: dict) -> str:
    """The ``diagnosis`` section: every drum folder diagnosed under ``<processed>/diagnosis``
    (arguments: ``benchkit.pipeline.report``); where the last run diagnosed or skipped (as
    current) any folder, a folder among neither is marked as left from an earlier run."""
    root = processed / "diagnosis"
    found = sorted(root.glob("*/diagnosis.json")) if root.is_dir() else []
    body = (
        [] if found else ["<p class='muted'>No drum folder diagnosed (<code>benchkit pipeline --drums DIR</code>).</p>"]
    )
    in_run = {d["folder"] for d in run.get("diagnosed", [])} | set(run.get("diagnoses_skipped", []))
    for f in found:
        body += _folder(f, json.loads(f.read_text()), rep, bool(in_run) and f.parent.name not in in_run)
    return section("diagnosis", "Diagnosis", body)
