"""Rig equipment losses: input side (Section 3.1) and output side (Section 3.2, Eq. 37-38).

Reading adopted (``docs/paper-readings.md``): the paper labels 2.8035 e^(7e-5 n) "lower" and
1.4704 e^(5e-5 n) "upper", but the first is the *larger* loss at every speed. benchkit orders
the two curves by value at each speed (``low`` = smaller loss, ``high`` = larger) and never
trusts a label. A larger output-equipment loss gives a *smaller* CVT loss (Eq. 39), so the CVT
loss upper bound comes from the ``low`` curve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.stats import f as f_dist

from benchkit.io.errors import InputError
from benchkit.reduce.grouping import sorted_by

#: Eq. 37 and Eq. 38, argument n_p (CVT input speed) as printed
PAPER_CURVES = ((2.8035, 7e-5), (1.4704, 5e-5))


@dataclass(frozen=True)
class ExpCurve:
    """T = a exp(b n) [N·m] with n [r/min]."""

    a: float
    b: float

    def __call__(self, speed_rpm):
        return self.a * np.exp(self.b * np.asarray(speed_rpm, dtype=float))

    def to_dict(self) -> dict:
        return {"a": float(self.a), "b": float(self.b)}


@dataclass(frozen=True)
class OutputEquipmentLoss:
    """The two bound curves of the output-equipment loss and a central curve.

    ``speed`` says which shaft's speed the curves take: ``output`` (the output shaft, where the
    rig measured them) or ``input`` (n_p, as Eq. 37-38 are printed).
    """

    curves: tuple[ExpCurve, ExpCurve]
    central: ExpCurve | None
    speed: str
    source: str  # "runs", "campaign.json" or "paper"
    measured_speed_range_rpm: tuple[float, float] | None = None
    per_speed: list[dict] = field(default_factory=list)
    #: (speeds [r/min], variances of ln(mean loss) per speed) behind the central curve's fit, or
    #: None where the curve was not fitted to runs (:meth:`central_standard_uncertainty`)
    central_log_variance: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    #: variance of ln(loss) by which the equipment departs from T = a exp(b n) at any speed (the
    #: curve's lack of fit: the per-speed means' scatter about it beyond what their own scatter
    #: explains; 0 where it explains all of it)
    central_model_log_variance: float = 0.0

    def evaluate(self, speed_rpm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(low, central, high) loss [N·m] at ``speed_rpm``, ordered by value."""
        c1, c2 = self.curves[0](speed_rpm), self.curves[1](speed_rpm)
        low, high = np.minimum(c1, c2), np.maximum(c1, c2)
        central = self.central(speed_rpm) if self.central is not None else 0.5 * (low + high)
        return low, np.clip(central, low, high), high

    def central_standard_uncertainty(self, speed_rpm) -> np.ndarray:
        """Standard uncertainty [N·m] of the central curve at ``speed_rpm``, from its fit.

        The central curve is the least-squares line through ln(mean loss) per set speed; its value
        at speed n is a linear combination sum_k w_k(n) ln(mean_k) with the regression weights
        w_k(n) = 1/K + (n - n_mean)(n_k - n_mean) / S_nn, so Var ln T(n) = sum_k w_k(n)² Var ln(mean_k)
        (growing away from the measured speeds), plus the curve's lack of fit (the equipment is not
        exactly exponential: ``central_model_log_variance``). NaN where the curve was not fitted to runs.
        """
        n = np.asarray(speed_rpm, dtype=float)
        if self.central_log_variance is None or self.central is None:
            return np.full(n.shape, np.nan)
        x, var = (np.asarray(a, dtype=float) for a in self.central_log_variance)
        dx = x - x.mean()
        w = 1.0 / len(x) + np.multiply.outer(n - x.mean(), dx) / np.sum(dx**2)
        return self.central(n) * np.sqrt(np.sum(w**2 * var, axis=-1) + self.central_model_log_variance)

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "speed": self.speed,
            "curves": {
                "first": self.curves[0].to_dict(),
                "second": self.curves[1].to_dict(),
                "central": self.central.to_dict() if self.central else None,
            },
            "measured_speed_range_rpm": self.measured_speed_range_rpm,
            "per_speed": self.per_speed,
            "central_model_log_variance": self.central_model_log_variance,
            "central_log_variance": (
                None
                if self.central_log_variance is None
                else {"speeds_rpm": list(self.central_log_variance[0]), "variance": list(self.central_log_variance[1])}
            ),
        }


def paper_output_equipment() -> OutputEquipmentLoss:
    """Eq. 37-38 as printed, argument n_p."""
    return OutputEquipmentLoss(
        curves=(ExpCurve(*PAPER_CURVES[0]), ExpCurve(*PAPER_CURVES[1])), central=None, speed="input", source="paper"
    )


def fit_output_equipment(runs: pd.DataFrame, campaign_path: str) -> OutputEquipmentLoss:
    """Fit T = a exp(b n) bound curves to output-equipment runs (Section 3.2).

    ``runs`` has one row per used run with ``set_output_speed_rpm``, ``output_speed_rpm`` and
    ``output_torque_nm`` (the window-mean loss). Per set speed the statistics (mean, min, max)
    are taken; ln(min), ln(mean), ln(max) are fitted linearly in speed for the slopes b, then the
    bound curves' a are moved so that the low curve lies at or below, and the high curve at or
    above, every run: the bounds are an envelope of the measurements, not a fit through them.
    """
    n = runs["output_speed_rpm"].to_numpy()
    loss = runs["output_torque_nm"].to_numpy()
    if (loss <= 0).any():
        bad = runs.loc[loss <= 0, "file"].iloc[0]
        raise InputError(
            f"{campaign_path}/{bad}",
            "output-equipment loss (output_torque_nm) must be positive to fit T = a exp(b n) (Eq. 37-38)",
            channel="output_torque_nm",
        )
    g = runs.groupby("set_output_speed_rpm")
    t = g["output_torque_nm"]  # the loss
    stats = pd.DataFrame(
        {
            "speed_rpm": g["output_speed_rpm"].mean(),
            "mean_nm": t.mean(),
            "min_nm": t.min(),
            "max_nm": t.max(),
            "std_nm": t.std(),
            "n": t.size(),
        }
    ).reset_index()
    if len(stats) < 2:
        raise InputError(
            campaign_path,
            f"output-equipment runs at {len(stats)} speed(s); at least 2 are needed to "
            "fit the curves of Eq. 37-38 (or give output_equipment_loss in campaign.json)",
        )
    x = stats["speed_rpm"].to_numpy()

    def slope(col: str) -> float:
        return float(np.polyfit(x, np.log(stats[col].to_numpy()), 1)[0])

    b_lo, b_c, b_hi = slope("min_nm"), slope("mean_nm"), slope("max_nm")
    a_lo = float(np.min(loss / np.exp(b_lo * n)))
    a_hi = float(np.max(loss / np.exp(b_hi * n)))
    a_c = float(np.exp(np.mean(np.log(stats["mean_nm"].to_numpy()) - b_c * x)))
    per_speed = [{k: (float(v) if k != "n" else int(v)) for k, v in r.items()} for r in stats.to_dict("records")]
    return OutputEquipmentLoss(
        curves=(ExpCurve(a_lo, b_lo), ExpCurve(a_hi, b_hi)),
        central=ExpCurve(a_c, b_c),
        speed="output",
        source="runs",
        measured_speed_range_rpm=(float(x.min()), float(x.max())),
        per_speed=per_speed,
        central_log_variance=_log_mean_variance(stats, b_c, a_c),
        central_model_log_variance=_lack_of_fit_log_variance(stats, b_c, a_c),
    )


def _lack_of_fit_log_variance(stats: pd.DataFrame, b_c: float, a_c: float) -> float:
    """Variance of ln(loss) by which the equipment departs from the exponential curve: where the
    per-speed means scatter about the central curve more than their own scatter explains (a
    lack-of-fit F test at 5 %: residual variance, K - 2 degrees of freedom, over the means' pooled
    variance), the difference (method of moments); else 0, the curve fitting as well as the runs
    allow. With no speed holding two runs, the residual variance is all of it; with fewer than 3
    speeds nothing can be told (0)."""
    x = stats["speed_rpm"].to_numpy(float)
    if len(x) <= 2:
        return 0.0
    resid = np.log(stats["mean_nm"].to_numpy(float)) - np.log(a_c) - b_c * x
    s2 = float(np.sum(resid**2) / (len(x) - 2))
    own = np.asarray(_log_mean_variance(stats, b_c, a_c)[1], dtype=float)
    explained = float(np.mean(own)) if np.isfinite(own).all() else 0.0
    n = stats["n"].to_numpy(float)
    dof_within = float(np.sum(np.where(np.isfinite(stats["std_nm"].to_numpy(float)), n - 1.0, 0.0)))
    if dof_within <= 0:
        return s2  # the residual variance is the means' only scatter estimate: all of it counts
    if explained <= 0 or s2 / explained <= f_dist.ppf(0.95, len(x) - 2, dof_within):
        return 0.0 if explained > 0 else s2
    return s2 - explained


def _log_mean_variance(stats: pd.DataFrame, b_c: float, a_c: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Variance of ln(mean loss) at each set speed: the pooled within-speed relative variance of a
    single run over that speed's run count. Where no speed has two runs, the scatter of the per-speed
    means about the central curve (K - 2 degrees of freedom) stands in for it; with no degree of
    freedom left either, the variance is unknown (NaN: the budget then takes the bound half-width)."""
    x = stats["speed_rpm"].to_numpy(float)
    n = stats["n"].to_numpy(float)
    rel_var = (stats["std_nm"].to_numpy(float) / stats["mean_nm"].to_numpy(float)) ** 2
    dof = np.where(np.isfinite(rel_var), n - 1.0, 0.0)
    if dof.sum() > 0:
        var = np.full(len(x), np.sum(dof * np.nan_to_num(rel_var)) / dof.sum()) / n
    elif len(x) > 2:
        resid = np.log(stats["mean_nm"].to_numpy(float)) - np.log(a_c) - b_c * x
        var = np.full(len(x), np.sum(resid**2) / (len(x) - 2))
    else:
        var = np.full(len(x), np.nan)
    return tuple(float(v) for v in x), tuple(float(v) for v in var)


@dataclass(frozen=True)
class InputEquipmentLoss:
    """Input-equipment loss per speed (Section 3.1): mean of repeats, linear in speed.

    Beyond the measured speeds the end segments are extrapolated linearly (flagged per point).
    """

    speeds_rpm: np.ndarray
    loss_nm: np.ndarray
    std_nm: np.ndarray
    n: np.ndarray
    source: str

    def __call__(self, speed_rpm) -> np.ndarray:
        s = np.asarray(speed_rpm, dtype=float)
        if len(self.speeds_rpm) == 1:
            return np.full_like(s, self.loss_nm[0])
        y = np.interp(s, self.speeds_rpm, self.loss_nm)
        lo_slope = (self.loss_nm[1] - self.loss_nm[0]) / (self.speeds_rpm[1] - self.speeds_rpm[0])
        hi_slope = (self.loss_nm[-1] - self.loss_nm[-2]) / (self.speeds_rpm[-1] - self.speeds_rpm[-2])
        y = np.where(s < self.speeds_rpm[0], self.loss_nm[0] + lo_slope * (s - self.speeds_rpm[0]), y)
        return np.where(s > self.speeds_rpm[-1], self.loss_nm[-1] + hi_slope * (s - self.speeds_rpm[-1]), y)

    def standard_uncertainty(self, speed_rpm) -> np.ndarray:
        """Standard uncertainty of the mean loss [N·m]: s / sqrt(n), interpolated in speed.

        A speed measured once has no repeatability estimate; it takes the largest one seen. Between
        two measured speeds (no run at the speed itself) the loss is only known to lie between the
        two speeds' losses (it rises with speed): the rectangular half-width of that interval is
        added (in quadrature) to the interpolated s / sqrt(n).
        """
        u = np.where(self.n > 1, np.nan_to_num(self.std_nm) / np.sqrt(np.maximum(self.n, 1)), np.nan)
        if np.isnan(u).all():
            u = np.zeros_like(u)
        u = np.where(np.isnan(u), np.nanmax(u), u)
        s = np.asarray(speed_rpm, dtype=float)
        out = np.interp(s, self.speeds_rpm, u)
        if len(self.speeds_rpm) < 2:
            return out
        k = np.clip(np.searchsorted(self.speeds_rpm, s), 1, len(self.speeds_rpm) - 1)
        step = np.abs(self.loss_nm[k] - self.loss_nm[k - 1]) / (2.0 * np.sqrt(3.0))
        between = ~self.covers(s) & (s > self.speeds_rpm[0]) & (s < self.speeds_rpm[-1])
        return np.where(between, np.hypot(out, step), out)

    def covers(self, speed_rpm, tolerance: float = 0.02) -> np.ndarray:
        """Whether input-equipment runs were measured at ``speed_rpm`` (within ``tolerance``, relative)."""
        s = np.asarray(speed_rpm, dtype=float)
        return (np.abs(s[..., None] - self.speeds_rpm) <= tolerance * np.maximum(s[..., None], 1.0)).any(axis=-1)

    def extrapolated(self, speed_rpm) -> np.ndarray:
        s = np.asarray(speed_rpm, dtype=float)
        span = 0.01 * max(self.speeds_rpm[-1] - self.speeds_rpm[0], 1.0)
        return (s < self.speeds_rpm[0] - span) | (s > self.speeds_rpm[-1] + span)

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "speeds_rpm": self.speeds_rpm.tolist(),
            "loss_nm": self.loss_nm.tolist(),
            "std_nm": self.std_nm.tolist(),
            "n": self.n.tolist(),
        }


def input_equipment_from_runs(runs: pd.DataFrame) -> InputEquipmentLoss:
    """Mean input-equipment loss per set speed from used ``input_equipment`` runs."""
    g = runs.groupby("set_input_speed_rpm")
    t = g["input_torque_nm"]
    speed = g["input_speed_rpm"].mean().to_numpy(float)
    order = sorted_by(speed)
    return InputEquipmentLoss(
        speed[order],
        t.mean().to_numpy(float)[order],
        t.std().to_numpy(float)[order],
        t.size().to_numpy(int)[order],
        source="runs",
    )


def no_input_equipment() -> InputEquipmentLoss:
    """No input-equipment runs: zero loss (the summary warns)."""
    z = np.zeros(1)
    return InputEquipmentLoss(np.array([0.0]), z, z, np.array([0]), source="none")
