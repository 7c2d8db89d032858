"""Steady window of a run and whether the run is steady in it (signal processing, no physics).

Vectorised over the channels of a run (columns of one 2-D array): this is the reducer's per-file
hot path.

**Window.** The reference level of a channel is the median of the run's second half, its noise
the scaled median absolute deviation there. The window starts after the last first-half sample
outside ``max(noise_k * noise, rel_band * |ref|, abs_band)`` of the reference, plus ``guard_s``
(:func:`window_start`): a first-order transient that has just entered a 1 % band still biases
a window mean by a few hundredths of a N·m, the size of the bound width at high ratio.

**Drift** is judged against the run's own noise (:func:`drift_test`): the least-squares slope
of the channel over the window, its standard error from the residuals with their lag-1
autocorrelation (an AR(1) variance inflation (1 + rho) / (1 - rho), rho >= 0), and a two-sided t
test at ``drift_alpha`` per channel. On a steady run (stationary noise of any size) a channel is
rejected at that rate whatever its noise level, a run of k steadiness channels at most at
k x ``drift_alpha`` (1 % for the four channels of a ``cvt`` run at the default 0.25 %). A drift
within the sensor's accuracy, its class applied to its full scale (``campaign.json``
``sensors``; :data:`DEFAULT_ACCURACY_CLASS_PCT` of the full scale where none is stated), never
rejects a run: it cannot be told from the sensor's own error and moves no result beyond it.

**Stability**: the standard deviation in the window must stay below ``max_fluct_fs`` of the
channel's full scale (the sensor's, from ``campaign.json``; :func:`channel_scales`). Noise does
not bias a window mean; it enters the uncertainty through the repeat scatter. Only a
fluctuation no sensor noise explains (an oscillating controller, a slipping coupling) is a
reason to exclude.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats

from benchkit.io.robust import median_finite

#: full scale assumed for a speed channel whose sensor ``campaign.json`` does not state [r/min]
DEFAULT_SPEED_FULL_SCALE_RPM = 10_000.0
#: accuracy class assumed for a sensor ``campaign.json`` does not state (torque flanges and speed
#: encoders of test rigs are 0.02..0.1 % of full scale) [%]
DEFAULT_ACCURACY_CLASS_PCT = 0.05
#: largest lag-1 autocorrelation used in the variance inflation (beyond it the window holds too
#: few independent samples for any drift test; the inflation is then that of 0.95)
MAX_RHO = 0.95


@dataclass(frozen=True)
class SteadyRule:
    """How a run's steady window is found and judged (module docstring)."""

    noise_k: float = 5.0
    rel_band: float = 0.01
    abs_band: float = 0.2
    guard_s: float = 1.0  # the window starts this long after the band is entered (settling tail)
    max_settle_s: float = 3.0  # longer start-up transients are flagged 'transient'
    min_window_s: float = 4.0  # shorter steady windows exclude the run
    drift_alpha: float = 0.0025  # false-rejection rate of the drift test, per channel, on a steady run
    max_fluct_fs: float = 0.05  # largest standard deviation in the window, share of the full scale


@dataclass(frozen=True)
class ChannelScale:
    """A channel's full scale and its sensor's accuracy there (class x full scale), in the channel's unit."""

    full_scale: float
    accuracy: float = 0.0


def channel_scales(sensors: dict, limits: dict[str, float]) -> tuple[tuple[str, ChannelScale], ...]:
    """Per steadiness channel its :class:`ChannelScale`: from ``campaign.json``'s ``sensors``
    (``full_scale``, ``accuracy_class_pct``), else a full scale of half the channel's magnitude
    limit (torques: a flange is built to twice its nominal torque) or
    :data:`DEFAULT_SPEED_FULL_SCALE_RPM`, with :data:`DEFAULT_ACCURACY_CLASS_PCT`."""
    out = []
    for ch in ("input_speed_rpm", "input_torque_nm", "output_speed_rpm", "output_torque_nm"):
        s = sensors.get(ch)
        if s is not None:
            full, cls = s.full_scale, s.accuracy_class_pct
        else:
            full = DEFAULT_SPEED_FULL_SCALE_RPM if ch.endswith("_rpm") else 0.5 * limits.get(ch, 2.0e4)
            cls = DEFAULT_ACCURACY_CLASS_PCT
        out.append((ch, ChannelScale(full, cls / 100.0 * full)))
    return tuple(out)


def settle_index(x: np.ndarray, rule: SteadyRule) -> int:
    """First sample index after the start-up transient of the channels in ``x`` (1-D, or 2-D by
    column; finite, as :func:`~benchkit.io.run_log.validate_table` leaves a run)."""
    x = x.reshape(len(x), -1)
    half = len(x) // 2
    ref = median_finite(x[half:])
    dev = np.abs(x - ref)  # both halves' distance from the reference at once
    noise = 1.4826 * median_finite(dev[half:])
    band = np.maximum(np.maximum(rule.noise_k * noise, rule.rel_band * np.abs(ref)), rule.abs_band)
    hits = np.flatnonzero(dev[:half] > band)  # row-major: the last hit is in the last row outside
    return int(hits[-1]) // x.shape[1] + 1 if hits.size else 0


def window_start(x: np.ndarray, rule: SteadyRule, sample_rate_hz: float) -> int:
    """First sample of the steady window: after the transient (:func:`settle_index`) and the guard."""
    start = settle_index(x, rule)
    if start > 0:
        start = min(start + int(round(rule.guard_s * sample_rate_hz)), len(x))
    return start


@dataclass(frozen=True)
class DriftTest:
    """Per channel: the drift over the window [channel unit], its standard error, the t statistic,
    the window's standard deviation (n - 1) and its mean."""

    drift: np.ndarray
    se: np.ndarray
    t: np.ndarray
    critical: float
    sd: np.ndarray
    mean: np.ndarray


def drift_test(w: np.ndarray, alpha: float) -> DriftTest:
    """Least-squares trend of each column of ``w`` with an autocorrelation-corrected standard error
    (module docstring): the drift is the fitted change from the window's first to its last sample."""
    w = w.reshape(len(w), -1)
    n = len(w)
    mean = np.add.reduce(w, axis=0) / n  # (numpy.mean's sum and division, without its dispatch)
    if n < 4:
        nan = np.full(w.shape[1], np.nan)
        return DriftTest(nan, nan, nan, np.inf, nan, mean)
    k, k_col = _centred_index(n)
    sxx = n * (n * n - 1) / 12.0  # sum of k² for k centred on the window's middle
    wc = w - mean
    slope = (k @ wc) / sxx
    resid = wc - k_col * slope
    ss = np.einsum("ij,ij->j", resid, resid)
    lag = np.einsum("ij,ij->j", resid[1:], resid[:-1])
    sd = np.sqrt((ss + slope * slope * sxx) / (n - 1))  # total sum of squares = residual + trend
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.minimum(np.maximum(lag / ss, 0.0), MAX_RHO)
        se_slope = np.sqrt(ss / (n - 2) / sxx * (1.0 + rho) / (1.0 - rho))
        t = np.abs(slope) / se_slope
    flat = ~(ss > 0)
    if flat.any():  # a constant channel: no noise to judge by; any trend at all is a drift
        t = np.where(flat, np.where(slope != 0, np.inf, 0.0), t)
    span = n - 1.0
    return DriftTest(slope * span, se_slope * span, t, _critical(alpha, n - 2), sd, mean)


@lru_cache(maxsize=256)
def _centred_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The sample index centred on a window of ``n`` samples, as a row and as a column (cached:
    one per window length; read-only)."""
    k = np.arange(n, dtype=float) - 0.5 * (n - 1)
    k.flags.writeable = False
    return k, k[:, None]


@lru_cache(maxsize=256)
def _critical(alpha: float, dof: int) -> float:
    """Two-sided critical value of Student's t at ``alpha`` (cached: one per window length)."""
    return float(stats.t.ppf(1.0 - alpha / 2.0, dof))


def steadiness_problem(
    names: list[str],
    w: np.ndarray,
    rule: SteadyRule,
    scales: dict[str, ChannelScale] | None = None,
    test: DriftTest | None = None,
) -> tuple[str, str] | None:
    """(channel, why) for the first channel of window ``w`` (2-D, by column) that is not steady
    (``test``: its :func:`drift_test`, where already computed)."""
    scales = scales or {}
    test = test if test is not None else drift_test(w, rule.drift_alpha)
    sd = test.sd
    for k, name in enumerate(names):
        sc = scales.get(name)
        floor = 0.0 if sc is None else sc.accuracy
        if test.t[k] > test.critical and abs(test.drift[k]) > floor:
            return name, (
                f"{name} drifts by {test.drift[k]:+.3g} over the steady window: {test.t[k]:.1f} standard errors "
                f"of its own noise ({test.se[k]:.2g}; limit {test.critical:.2f}, a {rule.drift_alpha:.2%} "
                f"false-rejection rate on a steady run) and more than the sensor's accuracy ({floor:.3g})"
            )
        if sc is not None and sd[k] > rule.max_fluct_fs * sc.full_scale:
            return name, (
                f"{name} fluctuates: standard deviation {sd[k]:.3g} in the steady window, more than "
                f"{rule.max_fluct_fs:.0%} of the full scale {sc.full_scale:g} (no sensor noise is that large)"
            )
    return None
