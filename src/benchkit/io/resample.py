"""Channels with their own time bases onto one time grid at the campaign's sample rate.

Rule (documented in docs/data-contract.md):

1. Each channel's raw time stamps are checked as a CSV's ``time_s`` is: strictly increasing, and
   the median sample interval within ``tolerance`` of ``1 / sample_rate_hz``. A channel logged at
   another rate is an error naming it; it is never resampled into place.
2. Channels that share identical time stamps (one MDF4 channel group, one TDMS waveform timing)
   are used as they are: nothing is interpolated.
3. Otherwise the grid starts at the latest first time stamp, steps ``1 / sample_rate_hz`` and
   ends at or before the earliest last time stamp (the span all channels cover); every channel is
   interpolated linearly onto it. A NaN sample spoils its neighbouring grid samples, which the
   run log's NaN checks then count.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchkit.io.errors import InputError
from benchkit.io.robust import median_finite


def check_time_base(path: Path, channel: str, t: np.ndarray, sample_rate_hz: float, tolerance: float) -> None:
    """Raise :class:`InputError` naming ``channel`` if its time stamps are not a steady
    ``sample_rate_hz`` sequence (strictly increasing, median interval within ``tolerance``)."""
    if len(t) < 2:
        raise InputError(path, f"only {len(t)} samples (truncated?)", channel=channel)
    dt = t[1:] - t[:-1]  # numpy.diff's values, without its dispatch
    if not (dt > 0).all():
        k = int(np.argmax(~(dt > 0))) + 2
        raise InputError(
            path,
            f"time stamps are not strictly increasing ({t[k - 2]:g} then {t[k - 1]:g} s at sample {k})",
            channel=channel,
        )
    med = float(median_finite(dt))
    nominal = 1.0 / sample_rate_hz
    if abs(med - nominal) > tolerance * nominal:
        raise InputError(
            path,
            f"sampled at {1 / med:.4g} Hz (median interval {med:.4g} s); campaign.json says "
            f"{sample_rate_hz:g} Hz, and every channel must be logged at that rate",
            channel=channel,
        )


def common_grid(
    path: Path, series: dict[str, tuple[str, np.ndarray, np.ndarray]], sample_rate_hz: float, tolerance: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One time grid and every channel's values on it.

    Parameters
    ----------
    path : Path
        The run's file, for messages
    series : dict[str, tuple[str, np.ndarray, np.ndarray]]
        Contract channel -> (source channel name, time stamps [s], values)
    sample_rate_hz : float
        The campaign's rate [Hz]
    tolerance : float
        Allowed relative deviation of a channel's median interval from 1 / rate

    Returns
    -------
    tuple
        (time_s [s], contract channel -> values on time_s)
    """
    items = list(series.items())
    checked: list[np.ndarray] = []  # distinct time bases, each checked once
    raw: list[bytes] = []  # their bytes: equal bytes are equal stamps (a checked base has no NaN)
    for _, (name, t, _) in items:
        if not any(_same_stamps(t, u, b) for u, b in zip(checked, raw)):
            check_time_base(path, name, t, sample_rate_hz, tolerance)
            checked.append(t)
            raw.append(t.tobytes())
    if len(checked) == 1:
        return checked[0], {c: v for c, (_, _, v) in items}
    start = max(float(t[0]) for _, t, _ in series.values())
    end = min(float(t[-1]) for _, t, _ in series.values())
    if end <= start:
        spans = ", ".join(f"{n} {t[0]:g}..{t[-1]:g} s" for n, t, _ in series.values())
        raise InputError(path, f"the channels' time spans do not overlap ({spans})")
    n = int(np.floor((end - start) * sample_rate_hz + 1e-6)) + 1
    grid = start + np.arange(n) / sample_rate_hz
    return grid, {c: np.interp(grid, t, v) for c, (_, t, v) in items}


def _same_stamps(t: np.ndarray, u: np.ndarray, u_bytes: bytes) -> bool:
    """``t`` holds the time stamps of the checked base ``u`` (``u_bytes``: its bytes): the same
    array, the same bytes, or (-0.0 against 0.0) equal values."""
    if t is u:
        return True
    if len(t) != len(u):
        return False
    return (t.dtype == u.dtype and t.tobytes() == u_bytes) or bool(np.array_equal(t, u))
