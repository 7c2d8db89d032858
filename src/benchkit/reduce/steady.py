"""Steady-window detection and per-run window statistics (signal processing, no physics).

Vectorised over the channels of a run (columns of one 2-D array): this is the reducer's
per-file hot path, so it does two medians per run rather than two per channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SteadyRule:
    """How a run's steady window is found and judged.

    The reference level of a channel is the median of the run's second half; its noise is the
    scaled median absolute deviation there. The window starts after the last first-half sample
    that lies outside ``max(noise_k * noise, rel_band * |ref|, abs_band)`` of the reference,
    plus ``guard_s``: a first-order transient that has just entered a 1 % band still biases a
    window mean by a few hundredths of a N·m, which is the size of the bound width at high ratio.
    """

    noise_k: float = 5.0
    rel_band: float = 0.01
    abs_band: float = 0.2
    guard_s: float = 1.0  # the window starts this long after the band is entered (settling tail)
    max_settle_s: float = 3.0  # longer start-up transients are flagged 'transient'
    min_window_s: float = 4.0  # shorter steady windows exclude the run
    max_drift_rel: float = 0.01  # allowed change of the mean from first to last third of the window
    max_drift_abs: float = 0.5
    max_cv: float = 0.05  # allowed coefficient of variation in the window ...
    max_fluct_abs: float = 1.5  # ... unless the standard deviation is below this (sensor noise on small values)


def settle_index(x: np.ndarray, rule: SteadyRule) -> int:
    """First sample index of the steady window of the channels in ``x`` (1-D, or 2-D by column)."""
    x = x.reshape(len(x), -1)
    half = len(x) // 2
    tail = x[half:]
    ref = np.median(tail, axis=0)
    noise = 1.4826 * np.median(np.abs(tail - ref), axis=0)
    band = np.maximum(np.maximum(rule.noise_k * noise, rule.rel_band * np.abs(ref)), rule.abs_band)
    outside = (np.abs(x[:half] - ref) > band).any(axis=1)
    hits = np.flatnonzero(outside)
    return int(hits[-1]) + 1 if hits.size else 0


def steadiness_problem(names: list[str], w: np.ndarray, rule: SteadyRule) -> tuple[str, str] | None:
    """(channel, why) for the first channel of window ``w`` (2-D, by column) that is not steady."""
    third = max(len(w) // 3, 1)
    m0, m1 = w[:third].mean(axis=0), w[-third:].mean(axis=0)
    mean, sd = w.mean(axis=0), w.std(axis=0)
    drift_limit = np.maximum(rule.max_drift_rel * np.abs(mean), rule.max_drift_abs)
    fluct_limit = np.maximum(rule.max_cv * np.abs(mean), rule.max_fluct_abs)
    for k, name in enumerate(names):
        if abs(m1[k] - m0[k]) > drift_limit[k]:
            return name, f"{name} drifts by {m1[k] - m0[k]:+.3g} over the steady window (limit {drift_limit[k]:.3g})"
        if sd[k] > fluct_limit[k]:
            return name, (
                f"{name} fluctuates: standard deviation {sd[k]:.3g} (limit {fluct_limit[k]:.3g}, "
                f"{rule.max_cv:.0%} of the mean)"
            )
    return None
