"""One task of a sweep: a chunk of variants of one driveline group over one cycle.

:func:`run_chunk` is the only function a backend runs. It is pure (its result depends only on
its argument) and never raises: a variant that cannot run is returned with its error, and if
the batch itself fails, each variant is retried alone so that only the culprit fails.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from benchkit.backends.base import describe
from benchkit.sim.batch import BATCH_COLUMNS, BATCH_PARAMETERS, simulate_batch
from benchkit.sim.cycles import Cycle
from benchkit.sim.model import Driveline
from benchkit.sweep.base import SweepBase

#: results of a variant (the simulator's batch columns without the parameters), then its error
RESULT_COLUMNS = tuple(c for c in BATCH_COLUMNS if c not in BATCH_PARAMETERS)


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
    key = (base.digest, engine_scale, schedule, base.schedule_digests.get(schedule))  # a CSV by content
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
    kw = {name: np.array([v[name] for v in variants], dtype=float) for name in BATCH_PARAMETERS}
    return simulate_batch(dl, task.cycle, task.mode, lower_loss=task.base.lower_loss,
                          upper_loss=task.base.upper_loss, dt_s=task.dt_s, **kw)


def _rows(keys, frame) -> list[dict]:
    rows = []
    for key, rec in zip(keys, frame[list(RESULT_COLUMNS)].to_dict("records")):
        finite = all(np.isfinite(rec[c]) for c in ("fuel_l", "distance_km", "l_per_100km"))
        rows.append({"variant_key": key, **rec,
                     "error": "" if finite else "the simulation gave a non-finite fuel or distance"})
    return rows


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
