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


def sweeps_section(processed: Path, rep: Path, run: dict) -> str:
    import pandas as pd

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
        best = f.parent / "best.csv"
        if best.is_file():
            b = pd.read_csv(best).groupby("cycle", sort=False).head(BEST_ROWS)
            cols = [c for c in ["cycle", "variant_id", *swept, "l_per_100km", "seconds_outside_tolerance"] if c in b]
            body.append(
                table(
                    cols,
                    [[_cell(r[c]) for c in cols] for _, r in b.iterrows()],
                    2,
                    f"Best designs: the {BEST_ROWS} lowest L/100 km per cycle among those that followed "
                    f"the trace (at most {esc(str(m.get('trace_limit_s', '')))} s outside its tolerance).",
                )
            )
        plots = sorted((f.parent / "plots").glob("*.png"))
        body += [img(p) for p in plots]
        body.append(files(rep, [f, f.parent / "results.parquet", best, f.parent / "summary.csv", *plots]))
    return section("sweeps", "Sweeps", body)
