"""One task of a sweep: a chunk of variants of one driveline group over one cycle.

:func:`run_chunk` is the only function a backend runs. It is pure (its result depends only on
its argument) and never raises: a variant that cannot run is returned with its error, and if
the batch itself fails, each variant is retried alone so that only the culprit fails.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from benchkit.backends.base import describe
from benchkit.sim.batch import BATCH_COLUMNS, BATCH_PARAMETERS, simulate_batch
from benchkit.sim.cycles import Cycle
from benchkit.sim.model import Driveline
from benchkit.sweep.base import SweepBase

#: results of a variant (the simulator's batch columns without the parameters), then its error
RESULT_COLUMNS = tuple(c for c in BATCH_COLUMNS if c not in BATCH_PARAMETERS)
#: the results that are numbers: a variant that ran has a finite value in every one
VALUE_COLUMNS = tuple(c for c in RESULT_COLUMNS if c != "within_tolerance")


@dataclass(frozen=True)
class ChunkTask:
    """Variants that share a driveline group (engine scale, schedule) and a cycle.

    ``variants`` holds ``(variant_key, batch_params)`` pairs; ``batch_params`` maps every name
    of :data:`benchkit.sim.batch.BATCH_PARAMETERS` to the variant's effective value.
    """

    base: SweepBase
    engine_scale: float
    schedule: str | None  # None: the base's; "optimal": the variogram; else a key of base.schedules
    cycle: Cycle
    mode: str
    dt_s: float
    variants: tuple[tuple[str, dict], ...]


_GROUP_CACHE: OrderedDict = OrderedDict()  # per process: a group's driveline is built once


def group_driveline(base: SweepBase, engine_scale: float, schedule: str | None) -> Driveline:
    """The base driveline with the group's engine and schedule (cached per process)."""
    key = (
        base.digest,
        engine_scale,
        schedule,
        base.schedule_digests.get(schedule) if schedule is not None else None,
    )  # a CSV by content
    if key in _GROUP_CACHE:
        _GROUP_CACHE.move_to_end(key)
        return _GROUP_CACHE[key]
    from benchkit.sim.engine import scale_engine
    from benchkit.sim.presets import variogram_for

    dl = base.driveline
    if engine_scale != 1.0:
        dl = replace(dl, engine=scale_engine(dl.engine, engine_scale))
    if schedule == "optimal" or (schedule is None and base.schedule_generated and engine_scale != 1.0):
        dl = replace(dl, schedule=variogram_for(dl))
    elif schedule is not None:
        dl = replace(dl, schedule=base.schedules[schedule])
    _GROUP_CACHE[key] = dl
    while len(_GROUP_CACHE) > 8:
        _GROUP_CACHE.popitem(last=False)
    return dl


def _simulate(dl: Driveline, task: ChunkTask, variants: list[dict]):
    # the keys are BATCH_PARAMETERS, each a keyword of simulate_batch taking one value per variant
    kw: dict[str, Any] = {name: np.array([v[name] for v in variants], dtype=float) for name in BATCH_PARAMETERS}
    return simulate_batch(
        dl,
        task.cycle,
        task.mode,
        lower_loss=task.base.lower_loss,
        upper_loss=task.base.upper_loss,
        dt_s=task.dt_s,
        **kw,
    )


def nonfinite(frame: pd.DataFrame, columns: Sequence[str] = VALUE_COLUMNS) -> np.ndarray:
    """Where the ``columns`` of ``frame`` hold no finite number (NaN, ±inf, missing): a boolean
    array, rows x columns. The one check of the sweep's tables (task, store, result table)."""
    return ~np.isfinite(frame[list(columns)].to_numpy(dtype=float, na_value=np.nan))


def nonfinite_named(frame: pd.DataFrame, k: int, columns: Sequence[str] = VALUE_COLUMNS) -> str:
    """Row ``k``'s non-finite ``columns`` with their values: ``"cvt_loss_j (nan), l_per_100km (inf)"``."""
    bad = nonfinite(frame.iloc[[k]], columns)[0]
    return ", ".join(f"{c} ({frame[c].iloc[k]})" for c, b in zip(columns, bad) if b)


def simulation_problems(frame: pd.DataFrame) -> list[str]:
    """Per variant of a batch result: '' when every result is a finite number, else why not."""
    bad = np.asarray(nonfinite(frame).any(axis=1), dtype=bool)
    return [f"the simulation gave a non-finite {nonfinite_named(frame, k)}" if b else "" for k, b in enumerate(bad)]


def _rows(keys, frame) -> list[dict]:
    """One row per variant; a variant whose results are not all finite failed (the reason names
    the columns): it is recorded with the reason, never as a result."""
    res = frame[list(RESULT_COLUMNS)].reset_index(drop=True)
    problems = simulation_problems(res)
    return [
        {"variant_key": key, **rec, "error": problem}
        for key, rec, problem in zip(keys, res.to_dict("records"), problems)
    ]


def _failed(key: str, error: str) -> dict:
    return {"variant_key": key, **dict.fromkeys(RESULT_COLUMNS, np.nan), "error": error}


def run_chunk(task: ChunkTask) -> list[dict]:
    """Simulate every variant of ``task``; one row per variant (never raises)."""
    keys = [k for k, _ in task.variants]
    params = [p for _, p in task.variants]
    try:
        dl = group_driveline(task.base, task.engine_scale, task.schedule)
    except Exception as exc:  # noqa: BLE001 - the group's variants fail, the sweep goes on
        return [_failed(k, f"building the driveline: {describe(exc)}") for k in keys]
    try:
        return _rows(keys, _simulate(dl, task, params))
    except Exception:  # noqa: BLE001 - isolate the variant at fault
        pass
    rows = []
    for k, p in task.variants:
        try:
            rows += _rows([k], _simulate(dl, task, [p]))
        except Exception as exc:  # noqa: BLE001
            rows.append(_failed(k, describe(exc)))
    return rows
