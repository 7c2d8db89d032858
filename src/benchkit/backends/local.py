"""In-process and local-process backends (the standard library's process pool)."""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from benchkit.backends.base import Backend, TaskOutcome, describe


class InProcessBackend(Backend):
    """Every task in this process, one after the other (the simulator batches within a task)."""

    name = "inprocess"

    def __init__(self, workers: int = 0):
        super().__init__(1)

    def imap_unordered(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[TaskOutcome]:
        for i, task in enumerate(tasks):
            try:
                res = fn(task)
            except Exception as exc:  # noqa: BLE001 - reported per task, the caller goes on
                yield TaskOutcome(i, error=describe(exc))
            else:
                yield TaskOutcome(i, result=res)


class ProcessBackend(Backend):
    """A pool of ``workers`` local processes (forked on Linux: no re-import per worker)."""

    name = "processes"

    def __init__(self, workers: int = 0):
        super().__init__(workers)
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
        return self._pool

    def imap_unordered(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[TaskOutcome]:
        tasks = list(tasks)
        if self.workers == 1 or len(tasks) <= 1:  # a pool of one buys nothing but start-up time
            yield from InProcessBackend().imap_unordered(fn, tasks)
            return
        pool = self._executor()
        futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    yield TaskOutcome(i, result=fut.result())
                except BrokenProcessPool as exc:
                    yield TaskOutcome(i, error=f"worker process died: {describe(exc)}")
                except Exception as exc:  # noqa: BLE001
                    yield TaskOutcome(i, error=describe(exc))
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
