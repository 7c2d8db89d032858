"""Every point against the campaign's loss surface (a robust smooth fit) and its grid neighbours.

**Surface.** A CVT's loss at one ratio is a smooth function of speed and torque: drag (about
sqrt n), the pump (n, and the line pressure with T n), belt and gears (T), slip (T²). Per nominal
ratio the points' losses are fitted with those terms (:data:`TERMS`, as many as the grid's speeds
and torques support) by iteratively reweighted least squares with Tukey's bisquare. Each point is
judged on its prediction from a fit *without it* (so it cannot mask itself): every point is
screened with the robust fit's leverages (exact for its final weights), and a point near the limit
is fitted again from scratch without it. A point departs when

    |loss - prediction| > DEPART_K x max(u95 of the point, the fit's robust scatter)

("many of its own u95", and never less than the surface's own roughness). Its likely cause is
then tried (:data:`HYPOTHESES`): the loss it would have with one torque channel in lbf·ft or kN·m
or with its sign flipped. Where one brings the point back onto the surface (within
:data:`CAUSE_K` x max(u95, scatter)) the point's runs are excluded with that cause named;
otherwise the point is kept and flagged ``off_surface``. Ratios with too few points for the fit
(fewer than the terms + 3) are not checked here.

**Neighbours** (every torque sweep, one ratio and set speed, on the points the surface did not
exclude): a transmission's output torque rises with its input torque and its loss does not fall
(0 < incremental efficiency <= 1). A pair of torque neighbours where the output torque referred
to the input falls, or the loss falls, by more than the root sum of their u95 breaks that; the
point of the pair that one of the :data:`HYPOTHESES` puts back in order (with its other neighbour
too; a point with a negative output torque is tried first) is excluded with the cause named,
else both are flagged ``off_surface``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from benchkit.reduce.causes import NM_PER_LBFFT
from benchkit.reduce.grouping import group_rows, median, sorted_by

#: how many of max(u95, scatter) a point may depart from the surface
DEPART_K = 5.0
#: a cause explains a departure when its corrected loss lies within this many of the same limit
CAUSE_K = 2.0
#: bisquare tuning constant (95 % efficiency at the normal) and iterations
_BISQUARE_C, _ITER = 4.685, 30


def _terms(x: np.ndarray, t: np.ndarray, n_speeds: int, n_torques: int) -> np.ndarray:
    cols = [np.ones_like(x)]
    if n_torques >= 2:
        cols.append(t)
    if n_speeds >= 2:
        cols.append(x)
    if n_speeds >= 2 and n_torques >= 2:
        cols.append(t * x)
    if n_torques >= 3:
        cols.append(t * t)
    if n_speeds >= 3:
        cols.append(np.sqrt(x))
    return np.column_stack(cols)


TERMS = "1, T, n, T·n, T² (3 or more torques), sqrt n (3 or more speeds); n in 1000 r/min, T the CVT input torque"


def _converged(new: np.ndarray, old: np.ndarray) -> bool:
    """``np.allclose(new, old, rtol=1e-10, atol=1e-12)``, written out (numpy's ``isclose`` formula)."""
    with np.errstate(invalid="ignore"):
        close = (np.abs(new - old) <= 1e-12 + 1e-10 * np.abs(old)) & np.isfinite(old) | (new == old)
    return bool(close.all())


def robust_fit(a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Bisquare IRLS (Huber first, from least squares): coefficients, the residuals' robust scale
    and the final weights."""
    beta = np.linalg.lstsq(a, y, rcond=None)[0]
    scale, w = 0.0, np.ones(len(y))
    for it in range(_ITER):
        r = y - a @ beta
        scale = 1.4826 * float(median(np.abs(r - median(r))))
        if scale <= 1e-12:
            break
        u = r / scale
        w = (
            np.minimum(1.0, 1.345 / np.maximum(np.abs(u), 1e-12))
            if it < 5
            else np.clip(1.0 - (u / _BISQUARE_C) ** 2, 0.0, None) ** 2
        )
        sw = np.sqrt(w)
        if np.count_nonzero(w) <= a.shape[1]:
            break
        new = np.linalg.lstsq(a * sw[:, None], y * sw, rcond=None)[0]
        done = it >= 5 and _converged(new, beta)
        beta = new
        if done:
            break
    return beta, scale, w


def _loo_screen(a: np.ndarray, y: np.ndarray, beta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Leave-one-out predictions of a weighted fit at its final weights: y - r / (1 - h) (exact for
    fixed weights; a point of weight 0 had no say, its prediction is the fit's)."""
    aw = a * w[:, None]
    inv = np.linalg.pinv(a.T @ aw)
    h = np.einsum("ij,jk,ik->i", aw, inv, a)
    r = y - a @ beta
    return y - r / np.maximum(1.0 - h, 1e-9)


@dataclass(frozen=True)
class Hypothesis:
    """A known error of one channel: the true torques (T_inc, T_dc) [N·m] had the point not had it."""

    name: str
    torques: Callable[[float, float], tuple[float, float]]


HYPOTHESES: tuple[Hypothesis, ...] = (
    Hypothesis("output_torque_nm logged in lbf·ft", lambda t_inc, t_dc: (t_inc, t_dc * NM_PER_LBFFT)),
    Hypothesis("output_torque_nm with its sign flipped", lambda t_inc, t_dc: (t_inc, -t_dc)),
    Hypothesis("input_torque_nm logged in lbf·ft", lambda t_inc, t_dc: (t_inc * NM_PER_LBFFT, t_dc)),
    Hypothesis("output_torque_nm logged in kN·m", lambda t_inc, t_dc: (t_inc, t_dc * 1e3)),
)


#: the points table's columns the checks read (as float arrays, :func:`_columns`)
_COLUMNS = (
    "set_ratio",
    "set_input_speed_rpm",
    "set_input_torque_nm",
    "cvt_input_torque_nm",
    "torque_loss_nm",
    "torque_loss_u95_nm",
    "input_torque_nm",
    "output_torque_nm",
    "input_equipment_loss_nm",
    "output_equipment_loss_nm",
    "ratio_measured",
)


def _columns(points: pd.DataFrame) -> dict:
    """The columns of :data:`_COLUMNS` as float arrays and ``point_id`` as a list, taken once."""
    col: dict = {c: points[c].to_numpy(float) for c in _COLUMNS}
    col["point_id"] = points["point_id"].tolist()
    return col


def _row(col: dict, i: int) -> dict:
    """Point ``i`` of :func:`_columns`' arrays: column -> value."""
    return {c: v[i] for c, v in col.items()}


def _fit_ratio(col: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict, Callable] | None:
    """(loss, leave-one-out prediction, tolerance, leave-one-out coefficients of the departing points,
    design) of the points ``rows`` of one ratio (:func:`_columns`). Every point is screened with the
    fit's leverages; a point near or past the limit is fitted again without it (the robust fit from
    scratch), and judged on that."""
    x = col["set_input_speed_rpm"][rows] / 1000.0
    t = col["cvt_input_torque_nm"][rows]
    y = col["torque_loss_nm"][rows]
    n_s, n_t = len(np.unique(x)), len(np.unique(col["set_input_torque_nm"][rows]))

    def design(xv, tv):
        return _terms(np.atleast_1d(xv), np.atleast_1d(tv), n_s, n_t)

    a = design(x, t)
    ok = np.isfinite(y) & np.isfinite(a).all(axis=1)
    if ok.sum() < a.shape[1] + 3:
        return None  # too few points to tell a departure from the fit
    beta, scale, w = robust_fit(a[ok], y[ok])
    tol = np.maximum(col["torque_loss_u95_nm"][rows], scale)
    pred = np.full(len(rows), np.nan)
    pred[ok] = _loo_screen(a[ok], y[ok], beta, w)
    betas = {}
    for k in np.flatnonzero(ok & (np.abs(y - pred) > 0.8 * DEPART_K * tol)):
        keep = ok.copy()
        keep[k] = False
        betas[k] = robust_fit(a[keep], y[keep])[0]
        pred[k] = float(a[k] @ betas[k])
    return y, pred, tol, betas, design


def corrected_loss(pt: Mapping, h: Hypothesis, i0: float) -> tuple[float, float]:
    """(T_H,in, loss) [N·m] of the point (or run) ``pt`` (column -> value) had its channel not had the
    error ``h``."""
    t_inc, t_dc = h.torques(float(pt["input_torque_nm"]), float(pt["output_torque_nm"]))
    t_h_in = t_inc - float(pt["input_equipment_loss_nm"])  # Eq. 40
    return t_h_in, t_h_in - (t_dc + float(pt["output_equipment_loss_nm"])) / (
        float(pt["ratio_measured"]) * i0
    )  # Eq. 39


def _order_breaks(t: np.ndarray, loss: np.ndarray, u95: np.ndarray) -> list[tuple[int, str]]:
    """(k, what breaks) for each torque-neighbour pair k, k + 1 out of physical order."""
    tol = np.hypot(u95[:-1], u95[1:])
    falls_out = (t[1:] - loss[1:]) < (t[:-1] - loss[:-1]) - tol
    falls_loss = loss[1:] < loss[:-1] - tol
    return [
        (int(k), "the output torque falls as the input torque rises")
        if falls_out[k]
        else (int(k), "the loss falls as the input torque rises (more torque out than added in)")
        for k in np.flatnonzero(falls_out | falls_loss)
    ]


def _culprit(col: dict, rows: np.ndarray, k: int, i0: float) -> tuple[int, Hypothesis, float] | None:
    """(position in ``rows``, cause, corrected loss) of the point of the broken pair ``k``, ``k + 1``
    (``rows``: one torque sweep in torque order) that a hypothesis puts back in order with its other
    neighbour too; None where none does."""
    t, loss, u95 = (col[c][rows] for c in ("cvt_input_torque_nm", "torque_loss_nm", "torque_loss_u95_nm"))
    # a point whose output torque is negative (the output machine driving) is the suspect first
    first = k if t[k] - loss[k] < 0 <= t[k + 1] - loss[k + 1] else k + 1
    for j in (first, 2 * k + 1 - first):
        for h in HYPOTHESES:
            t2, l2 = t.copy(), loss.copy()
            t2[j], l2[j] = corrected_loss(_row(col, rows[j]), h, i0)
            lo, hi = max(j - 1, 0), min(j + 2, len(t))
            if l2[j] >= -u95[j] and not _order_breaks(t2[lo:hi], l2[lo:hi], u95[lo:hi]):
                return j, h, l2[j]
    return None


def _neighbour_check(col: dict, i0: float, decision: list[str], reason: list[str]) -> None:
    """The neighbour rule of the module docstring, written into ``decision`` and ``reason`` (per
    point, in place), for the points the surface did not already exclude."""
    kept = np.flatnonzero([d != "exclude" for d in decision])
    ids = col["point_id"]
    for sweep in group_rows(col["set_ratio"][kept], col["set_input_speed_rpm"][kept]):
        rows = kept[sweep]
        rows = rows[sorted_by(col["cvt_input_torque_nm"][rows])]
        t, loss, u95 = (col[c][rows] for c in ("cvt_input_torque_nm", "torque_loss_nm", "torque_loss_u95_nm"))
        for k, what in _order_breaks(t, loss, u95):
            pair = f"{ids[rows[k]]} and {ids[rows[k + 1]]}: {what}"
            culprit = _culprit(col, rows, k, i0)
            if culprit:
                j, h, l2j = culprit
                decision[rows[j]] = "exclude"
                reason[rows[j]] = (
                    f"point {ids[rows[j]]} against its torque neighbours ({pair}): likely cause: {h.name} "
                    f"(the loss would be {l2j:.4g} N·m): excluded"
                )
            else:
                for i in (rows[k], rows[k + 1]):
                    if decision[i] == "ok":
                        decision[i], reason[i] = "flag", f"torque neighbours {pair}"


def surface_check(points: pd.DataFrame, i0: float) -> pd.DataFrame:
    """Per point (``points``' index): ``prediction``, ``limit`` [N·m], ``decision`` (ok, flag, exclude), ``reason``.

    ``points``: the points table (``points.parquet``'s columns).
    """
    col = _columns(points)
    prediction, limit = np.full(len(points), np.nan), np.full(len(points), np.nan)
    decision, reason = ["ok"] * len(points), [""] * len(points)
    for rows in group_rows(col["set_ratio"]):
        fit = _fit_ratio(col, rows)
        if fit is None:
            continue
        y, pred, tol, betas, design = fit
        prediction[rows] = pred
        limit[rows] = DEPART_K * tol
        for k in np.flatnonzero(np.abs(y - pred) > DEPART_K * tol):
            decision[rows[k]], reason[rows[k]] = _judge(_row(col, rows[k]), i0, pred[k], tol[k], betas[k], design)
    _neighbour_check(col, i0, decision, reason)
    return pd.DataFrame(
        {"prediction": prediction, "limit": limit, "decision": decision, "reason": reason}, index=points.index
    )


def _judge(pt: Mapping, i0: float, pred: float, tol: float, beta: np.ndarray, design: Callable) -> tuple[str, str]:
    """("exclude", reason naming the cause) where a hypothesis explains the departure, else ("flag", reason)."""
    loss = float(pt["torque_loss_nm"])
    what = (
        f"point {pt['point_id']}: torque loss {loss:.4g} N·m departs from the campaign's loss surface "
        f"({pred:.4g} N·m at this ratio, speed and torque; allowed ±{DEPART_K * tol:.2g} N·m, {DEPART_K:g} x "
        "max(u95, the surface's scatter))"
    )
    x = float(pt["set_input_speed_rpm"]) / 1000.0
    for h in HYPOTHESES:
        t_h_in, corrected = corrected_loss(pt, h, i0)
        expected = float(design(x, t_h_in)[0] @ beta)
        if abs(corrected - expected) <= CAUSE_K * tol:
            return "exclude", f"{what}: likely cause: {h.name} (the loss would be {corrected:.4g} N·m): excluded"
    return "flag", f"{what}: no unit or sign error explains it; kept and flagged off_surface"
