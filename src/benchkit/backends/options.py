"""The command-line options every command with a backend shares (``sweep``, ``fleet``, ``pipeline``)."""

from __future__ import annotations

from typing import Optional

import typer

BACKEND = typer.Option("processes", "--backend", help="Where simulations run: inprocess, processes (all cores) or dask.")
WORKERS = typer.Option(0, "--workers", min=0, help="Processes, or LocalCluster workers (0: one per core).")
SCHEDULER: Optional[str] = typer.Option(
    None, "--scheduler", help="Dask scheduler address (tcp://host:8786), or local-cluster to start one here; implies --backend dask.")


def open_backend(backend: str, workers: int, scheduler: Optional[str]):
    """The backend the options ask for, or a clean exit naming what is wrong."""
    from benchkit.backends import BackendError, get_backend
    from benchkit.cli_output import fail

    try:
        return get_backend(backend, workers=workers, scheduler=scheduler)
    except BackendError as exc:
        fail(exc)
