"""Output conventions shared by every command.

- The result (a table, the figures asked for) goes to stdout; with ``--json`` stdout holds
  exactly one JSON object instead, and the result's text goes to stderr (:func:`result`).
- Progress, notes ("wrote ...", "left out ...") and warnings go to stderr (:func:`err`).
- Exit status: 0 done; 1 bad input or something could not be produced; 2 usage error (an
  unknown option or choice, a path argument that does not exist); 3 ``pipeline`` locked.
"""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path

import typer

from benchkit.io.atomic import json_default


def err(msg: str) -> None:
    """A line for people, on stderr."""
    typer.echo(msg, err=True)


def result(text: str, as_json: bool = False) -> None:
    """The command's result for people: on stdout, or on stderr when ``--json`` holds stdout."""
    typer.echo(text, err=as_json)


def emit_json(obj: dict) -> None:
    """The command's result as exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=json_default) + "\n")
    sys.stdout.flush()


def fail(msg: object, code: int = 1) -> None:
    """Stop with a message (no traceback); 1 for bad input, 2 for usage."""
    err(f"error: {msg}")
    raise typer.Exit(code)


def require_path(path: Path, what: str = "file or folder") -> None:
    """A path argument that does not exist is a usage error (exit status 2)."""
    if not Path(path).exists():
        fail(f"{path}: no such {what}", 2)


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

    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        tid = bar.add_task(description, total=None)
        yield lambda done, total: bar.update(tid, completed=done, total=total)
