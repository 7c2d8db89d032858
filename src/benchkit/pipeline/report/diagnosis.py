"""The diagnosis section: per drum folder its origin (virtual or a lab's), cause, evidence, the
per-condition errors, the cause table with eligibility and selection, and its plots."""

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


def diagnosis_section(processed: Path, rep: Path, run: dict) -> str:
    root = processed / "diagnosis"
    found = sorted(root.glob("*/diagnosis.json")) if root.is_dir() else []
    body = (
        [] if found else ["<p class='muted'>No drum folder diagnosed (<code>benchkit pipeline --drums DIR</code>).</p>"]
    )
    in_run = {d["folder"] for d in run.get("diagnosed", [])} | set(run.get("diagnoses_skipped", []))
    for f in found:
        d = json.loads(f.read_text())
        virtual = bool((d.get("drum_folder") or {}).get("virtual"))
        measured = "measured (simulated by the virtual drum)" if virtual else "measured"
        body.append(
            f"<h3>{esc(f.parent.name)}: cause <code>{esc(d['cause'])}</code></h3>"
            + _origin(d)
            + (
                ""
                if not in_run or f.parent.name in in_run
                else "<p class='warn'>Not among the drum folders of the last run: left from an earlier one.</p>"
            )
            + f"<p>{esc(d['evidence'])}</p><p>Extension: {esc(d['extension'] or 'none')}. "
            f"Held-out max |error|: baseline {d['baseline_max_abs_error_pct']:.2f} %, extended "
            f"{d['extended_max_abs_error_pct']:.2f} %.</p>"
        )
        body.append(
            table(
                ["condition", "mode", "held out", measured, "baseline", "extended"],
                [
                    [
                        c["condition"],
                        c["mode"],
                        "yes" if c["held_out"] else "",
                        f"{c['measured_l_per_100km']:.3f}",
                        f"{c['forecast_l_per_100km']:.3f}",
                        f"{c['extended_l_per_100km']:.3f}",
                    ]
                    for c in d["conditions"]
                ],
                3,
                "L/100 km of this drum folder's tests; baseline and extended: benchkit's forecasts of the folder's car.",
            )
        )
        body.append(
            table(
                ["cause", "Holm p", "share of fuel [%]", "significant", "material", "eligible", "selected"],
                [
                    [
                        t["cause"],
                        f"{t['p_holm']:.2g}",
                        f"{t['share_pct']:+.2f}",
                        "yes" if t["significant"] else "",
                        "yes" if t["material"] else "",
                        "yes" if t.get("eligible") else "not eligible",
                        "yes" if t.get("selected") else "not selected",
                    ]
                    for t in d["tests"]
                ],
                1,
            )
        )
        for c in d.get("throttle_disagreements", []):
            body.append(
                f"<p class='warn'>{esc(c['file'])}: the logged engine torque disagrees with Eq. 1 at "
                f"the logged throttle by {c['median_abs_nm']:.1f} N·m (median; 90th percentile "
                f"{c['p90_abs_nm']:.1f} N·m; limit {c['limit_nm']:.1f} N·m).</p>"
            )
        plots = [f.parent / Path(p).name for p in d.get("plots", [])]  # beside diagnosis.json, wherever run from
        body += [img(p) for p in plots if p.is_file()]
        body.append(files(rep, [f, *plots, f.parent / "extensions"]))
    return section("diagnosis", "Diagnosis", body)
