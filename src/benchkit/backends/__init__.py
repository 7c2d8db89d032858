"""Where the simulations run: one interface, three backends (in-process, local processes, Dask).

Used by ``benchkit sweep``, ``benchkit fleet`` and the nightly pipeline's forecasts. A backend
only moves work; it never changes a result: each task is one call of a pure, importable
function on a picklable argument.
"""

from benchkit.backends.base import (
    BACKENDS,
    Backend,
    BackendError,
    TaskOutcome,
    get_backend,
)

__all__ = ["BACKENDS", "Backend", "BackendError", "TaskOutcome", "get_backend"]
