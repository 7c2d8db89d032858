"""Diagnosis plots: the named cause's residual against its covariate, with the residual its fitted
extension predicts drawn over the points; the forecast error before and after."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.atomic import atomic_write_png

COVARIATE = {
    "oil_temperature": ("oil_temp_c", "torque_residual_nm", "oil temperature [°C]", "engine-torque residual [N·m]"),
    "road_load": ("speed_kmh", "torque_residual_nm", "vehicle speed [km/h]", "engine-torque residual [N·m]"),
    "speed_interpolation": (
        "interp_minus_piecewise_nm",
        "torque_residual_nm",
        "interpolated - piecewise map loss [N·m]",
        "engine-torque residual [N·m]",
    ),
    "engine_map": ("engine_torque_nm", "fuel_residual_rel", "engine torque [N·m]", "relative fuel residual [-]"),
    "ratio_tracking": ("speed_kmh", "ratio_residual_log", "vehicle speed [km/h]", "ln(measured / scheduled ratio) [-]"),
}


def _load(s: pd.DataFrame, top: float | None) -> np.ndarray:
    if top is None:
        raise ValueError("the engine-map residual needs the engine's top torque (torque_top_nm)")
    return s["engine_torque_nm"].to_numpy(float) / top


def _col(s: pd.DataFrame, name: str) -> np.ndarray:
    return s[name].to_numpy(float)


def _oil_residual(e: dict, s: pd.DataFrame) -> np.ndarray:
    # the extension's no-load law where the diagnosis fitted it (``no_load_change_per_k``), else
    # the cause test's regression on the map's whole loss
    if "no_load_change_per_k" in e:
        return e["no_load_change_per_k"] * _col(s, "map_no_load_loss_nm") * (_col(s, "oil_temp_c") - 80.0)
    return e["loss_change_per_k"] * _col(s, "map_loss_nm") * (_col(s, "oil_temp_c") - 80.0)


#: per cause, the residual its fitted effect ``e`` predicts on samples ``s`` (``top``: the engine's
#: top torque [N·m]): the regressions of ``benchkit.diagnose.causes``
FITTED_RESIDUAL = {
    "road_load": lambda e, s, top: (
        _col(s, "gear_m")
        * (e["df0_n"] + e["df1_n_per_kmh"] * _col(s, "speed_kmh") + e["df2_n_per_kmh2"] * _col(s, "speed_kmh") ** 2)
    ),
    "oil_temperature": lambda e, s, top: _oil_residual(e, s),
    "speed_interpolation": lambda e, s, top: e["weight"] * _col(s, "interp_minus_piecewise_nm"),
    "engine_map": lambda e, s, top: e["bias"] + e["bias_per_load"] * _load(s, top),
    "ratio_tracking": lambda e, s, top: e["log_ratio_bias"] + e["log_ratio_per_kmh"] * _col(s, "speed_kmh"),
}


def fitted_residual(cause: str, effect: dict, samples: pd.DataFrame, torque_top_nm: float | None = None) -> np.ndarray:
    """The residual (``COVARIATE[cause][1]``) that the cause's fitted effect predicts per sample.

    Road load gear x (df0 + df1 u + df2 u²), oil temperature k x map loss x (oil - 80 °C) (the
    extension's law, k x the map's no-load loss x (oil - 80 °C), once the diagnosis fitted it), speed
    interpolation w x (interpolated - piecewise), engine map bias + bias_per_load x T_e / T_top
    (needs ``torque_top_nm``), ratio tracking bias + per_kmh x u (:data:`FITTED_RESIDUAL`).
    """
    if cause not in FITTED_RESIDUAL:
        raise ValueError(f"no fitted residual for cause '{cause}'; causes: {', '.join(FITTED_RESIDUAL)}")
    return np.asarray(FITTED_RESIDUAL[cause](effect, samples, torque_top_nm), dtype=float)


def _binned(x: np.ndarray, y: np.ndarray, n_bins: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """Mean x and mean y in up to ``n_bins`` bins of equal sample count along x (sorted by x)."""
    order = np.argsort(x, kind="stable")
    parts = [p for p in np.array_split(order, min(n_bins, len(order))) if len(p)]
    return np.array([x[p].mean() for p in parts]), np.array([y[p].mean() for p in parts])


def plot_diagnosis(
    samples: pd.DataFrame,
    conditions: list[dict],
    cause: str,
    folder: str | Path,
    effect: dict | None = None,
    torque_top_nm: float | None = None,
) -> list[Path]:
    """``residual_vs_covariate.png`` and ``error_before_after.png`` in ``folder``.

    ``effect``: the named cause's fitted effect (``CauseTest.effect``); with it the residual the
    extension predicts (:func:`fitted_residual`) is drawn over the points, as a line through its
    mean per bin of the covariate, beside the measured residual's mean per bin.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    show = cause if cause in COVARIATE else "road_load"
    x, y, xl, yl = COVARIATE[show]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    s = samples.sample(min(len(samples), 4000), random_state=0) if len(samples) else samples
    ax.scatter(s[x], s[y], s=3, alpha=0.4)
    ax.axhline(0, color="k", lw=0.8)
    if effect is not None and cause == show and len(samples):
        xs = samples[x].to_numpy(float)
        bx, by = _binned(xs, samples[y].to_numpy(float))
        ax.plot(bx, by, "o", color="k", ms=4, label="measured residual, mean per bin")
        fx, fy = _binned(xs, fitted_residual(cause, effect, samples, torque_top_nm))
        ax.plot(fx, fy, "-", color="tab:red", lw=2.0, label="fitted extension's predicted residual")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(
        f"residual against the covariate of '{show}' (training tests)" + ("" if cause == show else ": no cause named")
    )
    fig.tight_layout()
    out.append(atomic_write_png(folder / "residual_vs_covariate.png", fig))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    labels = [f"{c['condition']} {c['mode']}" + (" *" if c["held_out"] else "") for c in conditions]
    base = [
        100 * (c["forecast_l_per_100km"] - c["measured_l_per_100km"]) / c["measured_l_per_100km"] for c in conditions
    ]
    ext = [
        100 * (c["extended_l_per_100km"] - c["measured_l_per_100km"]) / c["measured_l_per_100km"] for c in conditions
    ]
    k = np.arange(len(conditions))
    ax.bar(k - 0.2, base, 0.4, label="baseline")
    ax.bar(k + 0.2, ext, 0.4, label="extended")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(k, labels, rotation=30, ha="right")
    ax.set_ylabel("forecast error [%] (forecast - measured) / measured")
    ax.set_title("per condition, * = held out (never seen by the extension)")
    ax.legend()
    fig.tight_layout()
    out.append(atomic_write_png(folder / "error_before_after.png", fig))
    return out
