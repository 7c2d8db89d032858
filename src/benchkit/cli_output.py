"""Output conventions shared by every command: people on stderr, one JSON object on stdout."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager

import typer

from benchkit.io.atomic import json_default


def err(msg: str) -> None:
    """A line for people, on stderr."""
    typer.echo(msg, err=True)


def emit_json(obj: dict) -> None:
    """The command's result as exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=json_default) + "\n")
    sys.stdout.flush()


def fail(msg: object, code: int = 1) -> None:
    """Stop with a message (no traceback); 1 for bad input, 2 for usage."""
    err(f"error: {msg}")
    raise typer.Exit(code)


@contextmanager
def progress_bar(description: str, show: bool):
    """A progress bar on stderr for ``on_progress(done, total)`` callbacks: yields the callback,
    or None when ``show`` is false (not a terminal, or ``--no-progress``)."""
    if not show:
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), console=Console(stderr=True), transient=True) as bar:
        tid = bar.add_task(description, total=None)
        yield lambda done, total: bar.update(tid, completed=done, total=total)
