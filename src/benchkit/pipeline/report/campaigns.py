"""The campaigns' sections: what each reduction used and excluded, and its map's figures (the
paper's Figures 4-6 and the bound width upper - lower beside them)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from benchkit.pipeline.report.html import esc, files, img, section, table


def campaign_names(processed: Path) -> list[str]:
    """Every reduced campaign under ``processed`` (a folder with ``reduction.json``)."""
    if not processed.is_dir():
        return []
    return sorted(p.name for p in processed.iterdir() if (p / "reduction.json").is_file())


def campaigns_section(processed: Path, campaigns: list[str], rep: Path) -> str:
    """The ``campaigns`` section: each campaign's reduction summary, its excluded runs and its files
    (arguments: ``benchkit.pipeline.report``)."""
    body = []
    for c in campaigns:
        red = json.loads((processed / c / "reduction.json").read_text())
        s = red.get("summary", {})
        body.append(f"<h3>Campaign {esc(c)}</h3>")
        body.append(
            table(
                ["what", "value"],
                [
                    ["points", s.get("n_points")],
                    ["runs used / excluded", f"{s.get('n_used')} / {s.get('n_excluded')}"],
                    ["output-equipment loss from", s.get("output_equipment_source")],
                    ["point flags", ", ".join(f"{k} {v}" for k, v in (s.get("flag_counts") or {}).items()) or "none"],
                    ["raw inputs sha256", red.get("raw_sha256", "")[:16]],
                    ["settings sha256", red.get("settings_sha256", "")[:16]],
                ],
                2,
            )
        )
        if red.get("excluded"):
            body.append(
                "<p>Excluded runs:</p>"
                + table(["file", "reason"], [[e["file"], e["reason"]] for e in red["excluded"][:50]], 2)
            )
        body.append(files(rep, [processed / c / n for n in ("reduction.json", "points.parquet", "runs.parquet")]))
    if not campaigns:
        body.append("<p class='muted'>No campaign reduced yet.</p>")
    return section("campaigns", "Campaigns", body)


def maps_sections(processed: Path, campaigns: list[str], rep: Path) -> str:
    """``maps`` (Figures 4-6 per campaign) and, right after it, ``bound-width`` (upper - lower at
    Figure 4's ratio, on its own colour scale)."""
    from benchkit.maps.artefact import list_versions, maps_dir, read_artefact
    from benchkit.maps.plots import write_figures

    figs, widths = [], []
    for c in campaigns:
        versions = list_versions(maps_dir(processed, c))
        if not versions:
            continue
        art = read_artefact(maps_dir(processed, c))
        m = art.maps
        head = f"<h3>Campaign {esc(c)}, map {esc(art.version)}</h3>"
        figs.append(
            head + f"<p>Map content {art.manifest['content_sha256'][:16]}; versions: {esc(', '.join(versions))}. "
            "Dots: measured cells; crosses: cells filled from neighbours.</p>"
        )
        with tempfile.TemporaryDirectory() as tmp:
            f4, width, f5, f6 = write_figures(
                m,
                tmp,
                band_index=int(abs(m.speeds_rpm - 2000).argmin()),
                loss_ratio_index=0,
                eta_ratio_index=int(abs(m.ratios - 0.7).argmin()),
            )
            figs += [img(f4), img(f5), img(f6)]
            widths.append(
                head + "<p>Upper minus lower bound of the torque loss at Fig. 4's ratio, per cell, on "
                "its own colour scale: on Fig. 4's scale the three panels look alike.</p>" + img(width)
            )
        files_line = files(rep, [art.path])
        figs.append(files_line)
        widths.append(files_line)
    empty = ["<p class='muted'>No map built yet.</p>"]
    return section("maps", "Maps (the paper's Figures 4-6)", figs or empty) + section(
        "bound-width", "Map bound width (upper - lower)", widths or empty
    )
