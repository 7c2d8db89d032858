"""Per-run reduction: read, validate, find the steady window, summarise. Runs in workers."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from benchkit.io.channel_map import LogSource
from benchkit.io.containment import resolve_inside
from benchkit.io.errors import InputError
from benchkit.io.run_log import CHANNELS_BY_KIND, RunLog, run_bytes, run_from_bytes
from benchkit.reduce.steady import SteadyRule, drift_test, steadiness_problem, window_start

#: channels whose steadiness decides the window, per kind of run
STEADY_CHANNELS = {k: [c for c in v if c not in ("time_s", "oil_temp_c")] for k, v in CHANNELS_BY_KIND.items()}
#: their columns in a run's :attr:`~benchkit.io.run_log.RunLog.matrix`
STEADY_COLUMNS = {k: [v.index(c) for c in STEADY_CHANNELS[k]] for k, v in CHANNELS_BY_KIND.items()}


@dataclass(frozen=True)
class RunJob:
    """What a worker needs to summarise one run (picklable, small)."""

    folder: str
    file: str
    kind: str
    sample_rate_hz: float
    duration_s: float
    oil_setpoint_c: float
    oil_tolerance_c: float
    rule: SteadyRule
    source: LogSource | None = None  # channel map and CSV dialect of campaign.json
    #: largest plausible |sample| per channel (``plausibility.channel_limits``); empty: no check
    limits: tuple = ()
    #: (channel, ChannelScale) of the steadiness channels (``steady.channel_scales``)
    scales: tuple = ()
    #: ``folder`` resolved once for the campaign ("" : resolved per run)
    real_folder: str = ""


#: fields of a run summary, in the order :func:`summarise_run` returns them
SUMMARY_FIELDS = (
    "file",
    "status",
    "reason",
    "flags",
    "sha256",
    "n_samples",
    "duration_s",
    "settle_time_s",
    "window_s",
    "input_speed_rpm",
    "input_torque_nm",
    "output_speed_rpm",
    "output_torque_nm",
    "oil_temp_c",
    "oil_temp_min_c",
    "oil_temp_max_c",
)


def summarise_run(job: RunJob) -> tuple:
    """Summarise one run as a tuple of :data:`SUMMARY_FIELDS` (tuples keep a 75,000-run
    campaign's summaries small). Never raises for bad input: status ``excluded`` and why."""
    row: dict = {"file": job.file, "status": "used", "reason": "", "flags": "", "sha256": ""}
    try:
        path = resolve_inside(job.folder, job.file, "runs.csv", job.real_folder or None)  # before a byte is read
        data, row["sha256"] = run_bytes(path)
        log = run_from_bytes(path, data, job.source, job.kind, job.sample_rate_hz, job.duration_s)
        _check_magnitudes(path, log, job.kind, job.limits)
        row.update(_window_stats(path, log, job))
        row["n_samples"] = log.n_samples
        row["duration_s"] = log.duration_s
    except InputError as exc:
        row["status"] = "excluded"
        row["reason"] = exc.reason
    except Exception as exc:  # noqa: BLE001 - one unreadable file never stops the campaign
        row["status"] = "excluded"
        row["reason"] = (
            f"could not be read ({type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''})"
        )
    return tuple(row.get(k, np.nan) for k in SUMMARY_FIELDS)


def _check_magnitudes(path: Path, log: RunLog, kind: str, limits: tuple[tuple[str, float], ...]) -> None:
    """Every sample within its channel's plausible magnitude, before anything is averaged
    (``limits``: (channel, largest plausible |sample|) pairs; the first channel beyond is named)."""
    if not limits:
        return
    if (np.abs(log.matrix) <= _bounds(kind, limits)).all():
        return
    ch = log.channels
    for name, limit in limits:
        if name not in ch:
            continue
        a = ch[name]
        bad = ~(np.abs(a) <= limit)
        if bad.any():
            k = int(np.argmax(bad))
            unit = {"_nm": "N·m", "rpm": "r/min", "_c": "°C"}.get(name[-3:], "")
            raise InputError(
                path,
                f"implausible: {name} = {a[k]:.4g} {unit} at t = {ch['time_s'][k]:g} s is beyond the "
                f"rig's declared range ±{limit:g} {unit} ({int(bad.sum())} sample(s))",
                channel=name,
            )


@lru_cache(maxsize=64)
def _bounds(kind: str, limits: tuple[tuple[str, float], ...]) -> np.ndarray:
    """The largest plausible |sample| of each column of a ``kind`` run's matrix (inf: no limit)."""
    by_channel = dict(limits)
    bound = np.array([by_channel.get(c, np.inf) for c in CHANNELS_BY_KIND[kind]])
    bound.flags.writeable = False
    return bound


def _window_stats(path: Path, log: RunLog, job: RunJob) -> dict:
    ch, flags = log.channels, log.flags
    rule = job.rule
    t = ch["time_s"]
    names = STEADY_CHANNELS[job.kind]
    x = np.ascontiguousarray(log.matrix[:, STEADY_COLUMNS[job.kind]])  # by row: the sums' order is fixed
    start = window_start(x, rule, job.sample_rate_hz)
    settle_s = float(t[start] - t[0]) if start < len(t) else float(t[-1] - t[0])
    window_s = float(t[-1] - t[start]) + 1.0 / job.sample_rate_hz if start < len(t) else 0.0
    if window_s < rule.min_window_s:
        raise InputError(
            path,
            f"never steady: the steady window is {window_s:.1f} s after a {settle_s:.1f} s "
            f"transient (at least {rule.min_window_s:g} s needed)",
        )
    if settle_s > rule.max_settle_s:
        flags = [*flags, "transient"]
    w = x[start:]
    test = drift_test(w, rule.drift_alpha)
    problem = steadiness_problem(names, w, rule, dict(job.scales), test)
    if problem:
        raise InputError(path, f"not steady: {problem[1]}", channel=problem[0])
    means = test.mean
    out = {"settle_time_s": settle_s, "window_s": window_s}
    for c in ("input_speed_rpm", "input_torque_nm", "output_speed_rpm", "output_torque_nm"):
        out[c] = float(means[names.index(c)]) if c in names else np.nan
    if "oil_temp_c" in ch:
        oil = ch["oil_temp_c"][start:]
        out["oil_temp_c"], out["oil_temp_min_c"], out["oil_temp_max_c"] = (
            float(np.add.reduce(oil) / len(oil)),  # numpy.mean's sum and division, without its dispatch
            float(np.minimum.reduce(oil)),
            float(np.maximum.reduce(oil)),
        )
        lo, hi = job.oil_setpoint_c - job.oil_tolerance_c, job.oil_setpoint_c + job.oil_tolerance_c
        if not lo <= out["oil_temp_c"] <= hi:
            raise InputError(
                path,
                f"oil temperature out of tolerance: mean {out['oil_temp_c']:.2f} °C in the steady "
                f"window, campaign allows {job.oil_setpoint_c:g} ± {job.oil_tolerance_c:g} °C",
                channel="oil_temp_c",
            )
        if out["oil_temp_min_c"] < lo or out["oil_temp_max_c"] > hi:
            flags = [*flags, "oil_out_of_tolerance"]
    else:
        out["oil_temp_c"] = out["oil_temp_min_c"] = out["oil_temp_max_c"] = np.nan
    return {**out, "flags": ",".join(flags)}
