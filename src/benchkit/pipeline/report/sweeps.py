"""The sweeps section: each sweep under ``processed/sweeps/`` (``benchkit pipeline --sweeps``) with
its spec, its number of designs, its best designs and its plots."""

from __future__ import annotations

import json
from pathlib import Path

from benchkit.pipeline.report.html import esc, files, img, section, table

#: best designs shown per sweep (``best.csv`` has up to ten per cycle)
BEST_ROWS = 5


def _cell(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def design_rows(m: dict, swept: list[str]) -> tuple[list[str], list[list[str]]]:
    """The best-designs table of a ``sweep.json`` (its ``designs_ranked`` records, the ones the
    command prints and ``best.csv`` holds): columns and rows, the first :data:`BEST_ROWS` per cycle."""
    from benchkit.sweep.designs import BOUND_PARAMETERS, design_parameters

    design = design_parameters(swept)
    bounded = any(p in BOUND_PARAMETERS for p in swept)
    cols = ["cycle", "rank", *design, "L/100 km", *(["map bounds L/100 km"] if bounded else []), "s outside"]
    rows = [
        [
            r["cycle"],
            str(r["rank"]),
            *(_cell(r[p]) for p in design),
            f"{r['l_per_100km']:.3f}",
            *([f"{r['l_per_100km_low']:.3f} .. {r['l_per_100km_high']:.3f}"] if bounded else []),
            f"{r['seconds_outside_tolerance']:.1f}",
        ]
        for r in m["designs_ranked"]
        if r["rank"] <= BEST_ROWS
    ]
    return cols, rows


def _best_table(m: dict, swept: list[str]) -> str:
    if "designs_ranked" not in m:
        return (
            "<p class='bad'>sweep.json written by an older benchkit: it has no 'designs_ranked' (its 'best' "
            "ranked the map's bounds as designs); run the sweep again.</p>"
        )
    cols, rows = design_rows(m, swept)
    return table(
        cols,
        rows,
        2,
        f"Best designs: the {BEST_ROWS} lowest L/100 km per cycle (mean map) among those that followed the "
        f"trace (at most {esc(str(m.get('trace_limit_s', '')))} s outside its tolerance); the map's lower and "
        "upper bounds are the bench's uncertainty, shown as a range on each design, never ranked as designs.",
    )


def sweeps_section(processed: Path, rep: Path, run: dict) -> str:
    """The ``sweeps`` section: every sweep under ``<processed>/sweeps``, and whether the last run
    ran it (arguments: ``benchkit.pipeline.report``)."""
    root = processed / "sweeps"
    found = sorted(root.glob("*/sweep.json")) if root.is_dir() else []
    ran = {s["sweep"] for s in run.get("sweeps_run", [])}
    current = set(run.get("sweeps_skipped", []))
    body = [] if found else ["<p class='muted'>No sweep run (<code>benchkit pipeline --sweeps DIR</code>).</p>"]
    for f in found:
        m = json.loads(f.read_text())
        spec = m.get("spec", {})
        name = spec.get("name", f.parent.name)
        swept = list(spec.get("parameters", {}))
        state = (
            "run by the last pipeline run"
            if name in ran
            else "current: its inputs unchanged in the last run"
            if name in current
            else "not among the last run's sweeps: left from an earlier one"
        )
        body.append(
            f"<h3>Sweep <code>{esc(name)}</code></h3>"
            + table(
                ["what", "value"],
                [
                    ["spec file", m.get("spec_file") or ""],
                    ["designs (variants)", m["variants"]],
                    ["swept parameters", ", ".join(swept)],
                    ["cycles", ", ".join(map(str, spec.get("run", {}).get("cycles", [])))],
                    ["rows (variant x cycle)", m["rows"]],
                    ["computed / reused / failed", f"{m['computed']} / {m['reused']} / {m['failed']}"],
                    ["map", f"{(m.get('map') or {}).get('campaign', '')} {(m.get('map') or {}).get('version', '')}"],
                    ["state", state],
                ],
                2,
            )
        )
        body.append(_best_table(m, swept))
        plots = sorted((f.parent / "plots").glob("*.png"))
        body += [img(p) for p in plots]
        body.append(
            files(rep, [f, f.parent / "results.parquet", f.parent / "best.csv", f.parent / "summary.csv", *plots])
        )
    return section("sweeps", "Sweeps", body)
