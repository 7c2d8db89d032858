"""Fleet plots: forecast against measured per cycle; error against the top attribute."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from benchkit.io.atomic import atomic_write_png


def plot_fleet(
    table: pd.DataFrame,
    attribute_values: pd.Series | None,
    attribute: str,
    folder: str | Path,
    extra_attributes: dict[str, pd.Series] | None = None,
) -> list[Path]:
    """Forecast vs measured (FTP, HWFET), the baseline error against the named cause
    (``error_vs_cause.png``) and against each attribute of ``extra_attributes``
    (``error_vs_<name>.png``: the attributes the extended model uses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, cyc in zip(axes, ("ftp", "hwfet")):
        meas = table[f"{cyc}_mpg"]
        ax.scatter(meas, table[f"baseline_{cyc}_mpg"], s=14, label="baseline")
        if f"extended_{cyc}_mpg" in table:
            ax.scatter(meas, table[f"extended_{cyc}_mpg"], s=14, marker="x", label="extended")
        lo, hi = float(meas.min()) * 0.85, float(meas.max()) * 1.15
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.plot([lo, hi], [lo * 1.1, hi * 1.1], "k:", lw=0.6)
        ax.plot([lo, hi], [lo * 0.9, hi * 0.9], "k:", lw=0.6, label="±10 %")
        ax.set_xlabel(f"measured {cyc.upper()} [mpg]")
        ax.set_ylabel(f"forecast {cyc.upper()} [mpg], held out")
        ax.legend()
    fig.tight_layout()
    out.append(atomic_write_png(folder / "forecast_vs_measured.png", fig))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if attribute == "cold_start":
        ax.scatter(table["baseline_bag3_err_pct"], table["baseline_bag1_err_pct"], s=14)
        lim = [
            float(table[["baseline_bag3_err_pct", "baseline_bag1_err_pct"]].min().min()) - 2,
            float(table[["baseline_bag3_err_pct", "baseline_bag1_err_pct"]].max().max()) + 2,
        ]
        ax.plot(lim, lim, "k--", lw=0.8, label="bag 1 = bag 3 (no cold-start effect)")
        ax.set_xlabel("baseline error, bag 3 (hot start) [%]")
        ax.set_ylabel("baseline error, bag 1 (cold start) [%]")
        ax.legend()
    elif attribute_values is not None:
        _error_against(ax, table, attribute_values, attribute)
    fig.tight_layout()
    out.append(atomic_write_png(folder / "error_vs_cause.png", fig))
    for name, values in (extra_attributes or {}).items():
        fig, ax = plt.subplots(figsize=(6, 4.5))
        _error_against(ax, table, values, name)
        fig.tight_layout()
        out.append(atomic_write_png(folder / f"error_vs_{name}.png", fig))
    return out


def _error_against(ax, table: pd.DataFrame, values: pd.Series, name: str) -> None:
    ax.scatter(values, table["baseline_ftp_err_pct"], s=14, label="FTP, baseline")
    ax.scatter(values, table["baseline_hwfet_err_pct"], s=14, marker="^", label="HWFET, baseline")
    if "extended_hwfet_err_pct" in table:
        ax.scatter(values, table["extended_hwfet_err_pct"], s=14, marker="x", label="HWFET, extended")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel(name)
    ax.set_ylabel("held-out error [%] (forecast - measured) / measured")
    ax.legend()
