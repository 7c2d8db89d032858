"""Sampled run logs: steady set points with start-up transients and sensor noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorNoise:
    """White sensor noise, standard deviations."""

    speed_rpm: float = 0.8
    input_torque_nm: float = 0.15
    input_torque_rel: float = 5e-4
    output_torque_nm: float = 0.5
    output_torque_rel: float = 5e-4
    oil_temp_c: float = 0.1


def time_axis(duration_s: float, sample_rate_hz: float) -> np.ndarray:
    """The sample times of a run log.

    Parameters
    ----------
    duration_s : float
        The run's length [s].
    sample_rate_hz : float
        The sample rate [Hz].

    Returns
    -------
    numpy.ndarray
        ``round(duration_s x sample_rate_hz)`` times from 0, 1 / ``sample_rate_hz`` apart, rounded to
        the microsecond [s].
    """
    n = int(round(duration_s * sample_rate_hz))
    return np.round(np.arange(n) / sample_rate_hz, 6)


def approach(t: np.ndarray, settle_s: float, start_fraction: float) -> np.ndarray:
    """Factor rising from ``start_fraction`` to 1 (first order, 1 % left at ``settle_s``)."""
    tau = max(settle_s, 1e-9) / np.log(100.0)
    return 1.0 - (1.0 - start_fraction) * np.exp(-t / tau)


def noisy(rng: np.random.Generator, value: np.ndarray, sd_abs: float, sd_rel: float = 0.0) -> np.ndarray:
    """``value`` with white Gaussian sensor noise of standard deviation ``sd_abs + sd_rel |value|``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The noise's random source.
    value : numpy.ndarray
        The true signal (in its channel's unit).
    sd_abs : float
        The noise's absolute standard deviation (same unit).
    sd_rel : float, optional
        Its part proportional to the signal [-].

    Returns
    -------
    numpy.ndarray
        The noisy signal, same shape.
    """
    sd = sd_abs + sd_rel * np.abs(value)
    return value + rng.normal(0.0, 1.0, size=value.shape) * sd
