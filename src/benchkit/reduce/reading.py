"""Reading a campaign's runs: ``runs.csv`` rows checked for duplicates, each listed run summarised
(in worker processes from 64 runs up), one table of runs with ``runs.parquet``'s column names."""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from collections.abc import Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.campaign_meta import CampaignMeta, read_campaign_meta
from benchkit.io.channel_map import LogSource, log_source
from benchkit.io.containment import safe_output_name
from benchkit.io.errors import InputError
from benchkit.io.lifeline import worker_init
from benchkit.io.run_index import RunIndex, read_run_index
from benchkit.provenance import tree_files
from benchkit.reduce.equipment_checks import stated_ranges
from benchkit.reduce.physics import MIN_INCREMENTAL_EFFICIENCY
from benchkit.reduce.plausibility import channel_limits
from benchkit.reduce.runs import SUMMARY_FIELDS, RunJob, summarise_run
from benchkit.reduce.steady import SteadyRule, channel_scales

#: runs.csv's set-point columns and their names in runs.parquet and points.parquet
SET_COLUMNS = {
    "ratio": "set_ratio",
    "input_speed_rpm": "set_input_speed_rpm",
    "input_torque_nm": "set_input_torque_nm",
    "output_speed_rpm": "set_output_speed_rpm",
}


@dataclass(frozen=True)
class Campaign:
    """What is known of a campaign folder before its runs are read."""

    folder: Path
    meta: CampaignMeta
    source: LogSource
    out_name: str
    limits: tuple
    scales: tuple
    equipment_ranges: dict
    min_incremental_efficiency: float
    index: RunIndex

    @property
    def id(self) -> str:
        return str(self.meta.campaign)


def open_campaign(folder: Path) -> Campaign:
    """``campaign.json`` and ``runs.csv`` of ``folder`` validated; :class:`InputError` naming the fault."""
    meta = read_campaign_meta(folder)  # fills the id with the folder's name where campaign.json has none
    cj = folder / "campaign.json"
    source = log_source(meta.model_extra, cj)
    limits = channel_limits(meta, cj)
    extra = meta.model_extra or {}
    return Campaign(
        folder=folder,
        meta=meta,
        source=source,
        out_name=safe_output_name(str(meta.campaign), cj),
        limits=tuple(limits.items()),
        scales=channel_scales(meta.sensors, limits),
        equipment_ranges=stated_ranges(extra, cj),
        min_incremental_efficiency=float(extra.get("min_incremental_efficiency", MIN_INCREMENTAL_EFFICIENCY)),
        index=read_run_index(folder, source.csv.encoding),
    )


def _executor(workers: int, n_jobs: int) -> Executor | None:
    """The pool of ``workers - 1`` processes that read beside this one (:func:`_shared`); None:
    this process reads alone."""
    w = workers or os.cpu_count() or 1
    if w <= 1 or n_jobs < 64:  # small campaigns: process start-up costs more than it saves
        return None
    return ProcessPoolExecutor(
        max_workers=w - 1,
        mp_context=mp.get_context("fork" if sys.platform != "win32" else "spawn"),
        initializer=worker_init,
        initargs=(os.getpid(),),
    )  # workers die with this process


def spreads(backend) -> bool:
    """Whether ``backend`` takes tasks elsewhere: any Dask cluster, or more than one local process."""
    return backend is not None and (backend.name == "dask" or backend.workers > 1)


def summarise_chunk(jobs: tuple[RunJob, ...]) -> list[tuple]:
    """The summaries of a chunk of runs: the task a backend runs per chunk (module level: importable)."""
    return [summarise_run(j) for j in jobs]


def _track(it: Iterable, total: int, label: str) -> Iterable:
    """``it`` with a progress bar on stderr."""
    from rich.console import Console
    from rich.progress import track

    return track(it, total=total, description=f"reducing {label}", console=Console(stderr=True), transient=True)


def _on_backend(jobs: list[RunJob], backend, progress: bool, label: str) -> Iterable[tuple]:
    """The summaries of ``jobs`` as chunks of tasks on ``backend``, in the jobs' order; a chunk the
    backend lost is an :class:`InputError` naming the campaign's ``runs.csv`` and the chunk's first file."""
    chunks = _chunks(jobs, backend.workers)
    done: dict[int, list[tuple]] = {}
    outs = backend.imap_unordered(summarise_chunk, chunks)
    for out in _track(outs, len(chunks), label) if progress else outs:
        if out.error:
            first = chunks[out.index][0]
            raise InputError(
                Path(first.folder) / "runs.csv",
                f"{len(chunks[out.index])} runs from {first.file} could not be read on the {backend.name} "
                f"backend: {out.error}",
            )
        done[out.index] = out.result
    return (row for k in range(len(chunks)) for row in done[k])


def _chunks(jobs: list[RunJob], workers: int) -> list[tuple[RunJob, ...]]:
    """``jobs`` in order, in chunks of about an eighth of a worker's share (1 to 256 runs)."""
    size = max(1, min(256, len(jobs) // (8 * workers)))
    return [tuple(jobs[k : k + size]) for k in range(0, len(jobs), size)]


def _shared(ex: Executor, chunks: list[tuple[RunJob, ...]]) -> Iterator[tuple]:
    """The summaries of the jobs in ``chunks`` in their order, read by ``ex``'s processes and by this one.

    Every chunk is queued on ``ex``; this process takes chunks from the back of the queue, each one
    no worker has started yet (its future can still be cancelled), until it meets the workers, and
    hands on the finished ones in order meanwhile (for the progress bar). Which process reads a
    chunk changes nothing in its summaries.
    """
    futures = [ex.submit(summarise_chunk, c) for c in chunks]
    here: dict[int, list[tuple]] = {}
    last = len(chunks) - 1
    for k in range(len(chunks)):
        while last >= k and not futures[k].done() and futures[last].cancel():  # queued: read it here
            here[last] = summarise_chunk(chunks[last])
            last -= 1
        yield from here.pop(k) if k in here else futures[k].result()


def summaries(jobs: list[RunJob], workers: int, progress: bool = False, label: str = "", backend=None) -> pd.DataFrame:
    """:func:`~benchkit.reduce.runs.summarise_run` of every job, as a table of :data:`SUMMARY_FIELDS`:
    on ``backend`` (in chunks) where it :func:`spreads`, else on ``workers`` local processes."""
    if spreads(backend) and len(jobs) > 1:
        return pd.DataFrame.from_records(list(_on_backend(jobs, backend, progress, label)), columns=SUMMARY_FIELDS)
    ex = _executor(workers, len(jobs))
    it: Iterable[tuple]
    if ex is None:
        it = map(summarise_run, jobs)
    else:
        it = _shared(ex, _chunks(jobs, workers or os.cpu_count() or 1))
    try:
        if progress:
            it = _track(it, len(jobs), label)
        return pd.DataFrame.from_records(list(it), columns=SUMMARY_FIELDS)
    finally:
        if ex is not None:
            ex.shutdown()


def refuse_duplicates(rows: pd.DataFrame) -> tuple[pd.DataFrame, list[dict]]:
    """The rows of ``runs.csv`` without second listings of a file or of a point's repeat, and those refused."""
    refused, keep = [], []
    keys = ["kind", "ratio", "input_speed_rpm", "input_torque_nm", "output_speed_rpm", "repeat"]
    first_of: dict = {}
    files: dict[str, int] = {}
    columns = {c: rows[c].tolist() for c in rows.columns}  # (a column's tolist: no per-cell dispatch)
    for rec in (dict(zip(columns, values)) for values in zip(*columns.values())):
        key = tuple("" if rec[k] != rec[k] else rec[k] for k in keys)  # (NaN: the one value unequal to itself)
        if rec["file"] in files:
            why = f"the same file is already listed in row {files[rec['file']]}"
        elif key in first_of:
            why = f"duplicate repeat {rec['repeat']} of the point in row {first_of[key]}; the first is used"
        else:
            first_of[key] = files[rec["file"]] = rec["row"]
            keep.append(True)
            continue
        refused.append({"file": rec["file"], "reason": f"runs.csv row {rec['row']}: {why}"})
        keep.append(False)
    return (rows[np.array(keep, dtype=bool)] if len(rows) else rows), refused


def unlisted_warning(folder: Path, listed: set[str]) -> str | None:
    """A warning naming files under ``runs/`` that ``runs.csv`` does not list (they are not read;
    hidden files and folders are not named)."""
    unlisted = [f for f in tree_files(folder) if f.startswith("runs/") and f not in listed]
    if not unlisted:
        return None
    return (
        f"{len(unlisted)} file(s) under runs/ are not listed in runs.csv and were not read: "
        + ", ".join(unlisted[:5])
        + (" ..." if len(unlisted) > 5 else "")
    )


def read_runs(
    c: Campaign, rule: SteadyRule, workers: int, progress: bool, backend=None
) -> tuple[pd.DataFrame, list[dict]]:
    """Every listed run summarised (``runs.parquet``'s names), and the rows of ``runs.csv`` refused."""
    rows, dup_refused = refuse_duplicates(c.index.rows)
    refused = [{"file": r["file"], "reason": r["reason"]} for r in c.index.refused.to_dict("records")] + dup_refused
    m = c.meta
    real = str(c.folder.resolve())
    jobs = [
        RunJob(str(c.folder), f, k, m.sample_rate_hz, m.run_duration_s, m.oil_temp_setpoint_c,
               m.oil_temp_tolerance_c, rule, c.source, c.limits, c.scales, real)
        for f, k in zip(rows["file"].tolist(), rows["kind"].tolist())
    ]  # fmt: skip
    summ = summaries(jobs, workers, progress, c.id, backend)
    runs = rows.reset_index(drop=True).rename(columns=SET_COLUMNS)
    runs = pd.concat([runs, summ.drop(columns="file")], axis=1)
    return runs, refused
