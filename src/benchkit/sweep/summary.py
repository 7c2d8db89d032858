"""Summaries of a sweep table: the effect of each swept parameter, and the best variants."""

from __future__ import annotations

import pandas as pd

#: a variant whose speed left the trace's tolerance band for longer than this cannot drive the
#: cycle as prescribed (too weak, too tall a gear) and is not ranked among the best [s]
TRACE_LIMIT_S = 5.0
SUMMARY_COLUMNS = (
    "cycle",
    "parameter",
    "value",
    "variants",
    "failed",
    "l_per_100km_mean",
    "l_per_100km_min",
    "l_per_100km_max",
)


def parameter_effects(table: pd.DataFrame, swept: list[str]) -> pd.DataFrame:
    """Per cycle, swept parameter and value: how many variants, and their L/100 km (mean, min, max)."""
    out = []
    for cycle, param in ((c, p) for c in table["cycle"].unique() for p in swept):
        t = table[table["cycle"] == cycle]
        for value, g in t.groupby(param, sort=True):
            ok = g[g["error"] == ""]["l_per_100km"]
            out.append(
                {
                    "cycle": cycle,
                    "parameter": param,
                    "value": str(value),
                    "variants": len(g),
                    "failed": int((g["error"] != "").sum()),
                    "l_per_100km_mean": ok.mean(),
                    "l_per_100km_min": ok.min(),
                    "l_per_100km_max": ok.max(),
                }
            )
    return pd.DataFrame(out, columns=list(SUMMARY_COLUMNS))


def best_variants(table: pd.DataFrame, swept: list[str], n: int = 10) -> pd.DataFrame:
    """The ``n`` lowest-fuel variants per cycle among those that ran and followed the trace."""
    ok = table[(table["error"] == "") & (table["seconds_outside_tolerance"] <= TRACE_LIMIT_S)]
    cols = ["cycle", "variant_id", *swept, "l_per_100km", "seconds_outside_tolerance", "cvt_loss_j"]
    parts = [g.nsmallest(n, "l_per_100km")[cols] for _, g in ok.groupby("cycle", sort=False)]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)
