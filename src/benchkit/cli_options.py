"""The options of every command that reads a map artefact (``forecast``, ``variogram``, ``maps``,
``diagnose``, ``fleet``), declared once so that they read alike, and a decorator for a set of
options several commands share."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Any, Optional, TypeVar

import typer

PROCESSED = typer.Option(Path("processed"), "--processed", help="Processed root holding <campaign>/maps/.")
CAMPAIGN: Optional[str] = typer.Option(
    None, "--campaign", help="Campaign whose CVT map to use (default: paper-sample, else the only one with a map)."
)
MAP_VERSION = typer.Option("latest", "--map-version", help="Map artefact version: latest, v0002 or 2.")

Command = TypeVar("Command", bound=Callable[..., Any])


def with_shared_options(*options: tuple[str, Any, Any]) -> Callable[[Command], Command]:
    """A decorator giving a command ``options`` after its own parameters, passed in its ``**options``.

    For commands that take the same set of options (``maps --speed N`` and ``maps show``): the set
    is declared once, and typer, which reads the command's signature, lists every option.

    Parameters
    ----------
    *options : tuple of (str, type, typer.Option)
        Each option's parameter name, its type (the annotation typer parses it with) and its
        ``typer.Option``, in the order ``--help`` lists them.

    Returns
    -------
    callable
        The decorator; it sets the command's ``__signature__`` and returns the command itself.
    """

    def decorate(command: Command) -> Command:
        sig = inspect.signature(command, eval_str=True)
        own = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        shared = [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=o, annotation=t) for n, t, o in options]
        # a function's __signature__ is what inspect (and so typer) reads; mypy's Callable lacks it
        command.__signature__ = sig.replace(parameters=[*own, *shared])  # type: ignore[attr-defined]
        return command

    return decorate


def renamed_choice(choices: type[StrEnum], renamed: dict[str, str], option: str):
    """A typer ``parser`` for a choice option whose former values are refused naming the new one.

    ``choices`` is the option's StrEnum; ``renamed`` maps former values to current ones. Exit
    status 2 (a usage error) either way, with the message ``'willans' was renamed ...``.
    """

    def parse(value):
        if isinstance(value, choices):
            return value
        if value in renamed:
            raise typer.BadParameter(
                f"{value!r} was renamed {renamed[value]!r} (benchkit 0.2.0); use {option} {renamed[value]}"
            )
        try:
            return choices(value)
        except ValueError:
            raise typer.BadParameter(f"{value!r} is not one of {', '.join(repr(c.value) for c in choices)}") from None

    return parse


def choice_metavar(choices: type[StrEnum]) -> str:
    """``[a|b|c]``: the choices as ``--help`` lists them."""
    return "[" + "|".join(c.value for c in choices) + "]"
