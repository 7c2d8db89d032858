"""What a diagnosis reports, built once from its JSON: the command's text and the report's tables.

``benchkit diagnose`` prints, and ``benchkit pipeline``'s report renders, the records these
functions build from the same ``diagnosis.json`` object (:func:`tables`), so the two can never
say different things: a figure is formatted here and nowhere else, a yes/no comes from the
JSON's boolean (``n/a`` where the JSON says null: selection and the within-test filter apply to
the torque causes only), and a p-value below the floor prints as ``< 1e-16``, never 0.
"""

from __future__ import annotations

from benchkit.stats import format_p

#: keys of older diagnosis.json files, with the name that replaced each
RENAMED_KEYS = {
    "tests": "cause_tests",
    "throttle_disagreements": "excluded (each with its flags)",
}

CONDITION_COLUMNS = ("condition", "mode", "repeat", "held out", "measured", "baseline", "extended")
CAUSE_COLUMNS = (
    "cause",
    "Holm p",
    "within-test p",
    "share of fuel [%]",
    "per test [%]",
    "significant",
    "material",
    "eligible",
    "selected",
    "named",
)
EXCLUDED_COLUMNS = ("file", "flags", "reason")


class OldDiagnosisError(ValueError):
    """A diagnosis.json written by an older benchkit (a renamed key); the message names the new one."""


def check_keys(doc: dict) -> None:
    """Refuse a diagnosis whose keys are the old spellings, naming the new ones."""
    old = [k for k in RENAMED_KEYS if k in doc]
    if old:
        raise OldDiagnosisError(
            "written by an older benchkit: "
            + "; ".join(f"key '{k}' is now '{RENAMED_KEYS[k]}'" for k in old)
            + ": run benchkit diagnose (or the pipeline) again"
        )


def yes_no(value: bool | None) -> str:
    """``yes`` / ``no`` for a JSON boolean, ``n/a`` for null (does not apply)."""
    return "n/a" if value is None else ("yes" if value else "no")


def condition_rows(doc: dict) -> list[list[str]]:
    """One row per drum test: :data:`CONDITION_COLUMNS` (fuel in L/100 km, 3 decimals)."""
    return [
        [
            c["condition"],
            c["mode"],
            str(c["repeat"]),
            yes_no(c["held_out"]),
            f"{c['measured_l_per_100km']:.3f}",
            f"{c['forecast_l_per_100km']:.3f}",
            f"{c['extended_l_per_100km']:.3f}",
        ]
        for c in doc["conditions"]
    ]


def cause_rows(doc: dict) -> list[list[str]]:
    """One row per cause test: :data:`CAUSE_COLUMNS`."""
    ranked = doc["causes_ranked"]
    return [
        [
            t["cause"],
            format_p(t["p_holm"]),
            format_p(t["p_within"]),
            f"{t['share_pct']:+.2f}",
            f"{t['share_abs_pct']:.2f}",
            yes_no(t["significant"]),
            yes_no(t["material"]),
            yes_no(t["eligible"]),
            yes_no(t["selected"]),
            yes_no(t["cause"] in ranked),
        ]
        for t in doc["cause_tests"]
    ]


def excluded_rows(doc: dict) -> list[list[str]]:
    """One row per test not diagnosed: :data:`EXCLUDED_COLUMNS`."""
    return [[e["file"], ", ".join(e["flags"]) or "-", e["reason"]] for e in doc["excluded"]]


def summary_lines(doc: dict) -> list[str]:
    """The cause, its evidence, the extension and the held-out errors, as sentences."""
    ranked = doc["causes_ranked"]
    lines = [
        f"cause: {doc['cause']}" + (f" (then {', '.join(ranked[1:])})" if len(ranked) > 1 else ""),
        f"evidence: {doc['evidence']}",
    ]
    if doc["extension"]:
        lines.append(f"extension: {doc['extension']}")
    refused = doc.get("refused_extension")
    if refused:
        lines.append(f"refused extension ({', '.join(refused['causes_ranked'])}): {refused['extension']}")
    lines.append(
        f"held-out max |error|: baseline {doc['baseline_max_abs_error_pct']:.2f} %, "
        f"extended {doc['extended_max_abs_error_pct']:.2f} %"
        + (f" (refused extension: {refused['extended_max_abs_error_pct']:.2f} %)" if refused else "")
    )
    return lines


def attribution_line(doc: dict) -> str:
    """The line a diagnosis prints for its fuel-error attribution.

    Parameters
    ----------
    doc : dict
        A diagnosis record (``diagnosis.json``), with ``fuel_error_attribution_pct``.

    Returns
    -------
    str
        ``"fuel error on the training tests, by cause [% of fuel]: road_load +0.12, ..."``.
    """
    return "fuel error on the training tests, by cause [% of fuel]: " + ", ".join(
        f"{k} {v:+.2f}" for k, v in doc["fuel_error_attribution_pct"].items()
    )


def tables(doc: dict) -> dict[str, tuple[tuple[str, ...], list[list[str]]]]:
    """The three tables of a diagnosis, ``name -> (columns, rows)``: ``conditions``, ``causes``,
    ``excluded``; OldDiagnosisError for a file with the old key names."""
    check_keys(doc)
    return {
        "conditions": (CONDITION_COLUMNS, condition_rows(doc)),
        "causes": (CAUSE_COLUMNS, cause_rows(doc)),
        "excluded": (EXCLUDED_COLUMNS, excluded_rows(doc)),
    }


def text_table(columns: tuple[str, ...], rows: list[list[str]], left: int = 1) -> list[str]:
    """Fixed-width lines: the first ``left`` columns left-aligned, the others right-aligned."""
    widths = [max([len(c), *(len(r[k]) for r in rows)]) for k, c in enumerate(columns)]

    def line(cells) -> str:
        return "  ".join(c.ljust(w) if k < left else c.rjust(w) for k, (c, w) in enumerate(zip(cells, widths)))

    return [line(columns), *(line(r) for r in rows)]


def text(doc: dict) -> str:
    """The command's text: the per-test table, the attribution, the cause table, the sentences."""
    t = tables(doc)
    lines = text_table(*t["conditions"], left=2)
    lines.append(attribution_line(doc))
    lines += ["  " + s for s in text_table(*t["causes"])]
    lines += summary_lines(doc)
    return "\n".join(lines)
