"""The one error type bad user input raises."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from pydantic import BaseModel

Model = TypeVar("Model", bound="BaseModel")


class InputError(Exception):
    """A user file is unusable. The message names the file, where, and what was expected.

    Parameters
    ----------
    path : str or Path
        Path of the offending file (or folder)
    problem : str
        What is wrong and what was expected, in words
    row : int, optional
        1-based data row, where one row is at fault
    channel : str, optional
        Column name, where one column is at fault
    """

    def __init__(self, path: str | Path, problem: str, *, row: int | None = None, channel: str | None = None):
        self.path = str(path)
        self.problem = problem
        self.row = row
        self.channel = channel
        where = []
        if row is not None:
            where.append(f"row {row}")
        if channel is not None:
            where.append(f"channel '{channel}'")
        loc = f" ({', '.join(where)})" if where else ""
        super().__init__(f"{self.path}{loc}: {problem}")

    @property
    def reason(self) -> str:
        """The message without the path, for tables that already name the file."""
        parts = []
        if self.row is not None:
            parts.append(f"row {self.row}")
        if self.channel is not None:
            parts.append(f"channel '{self.channel}'")
        prefix = (", ".join(parts) + ": ") if parts else ""
        return prefix + self.problem


def pydantic_problem(exc) -> str:
    """A pydantic ``ValidationError`` as one line naming every key at fault."""
    parts = []
    for e in exc.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        parts.append(f"key '{loc}': " + ("required key is missing" if e["type"] == "missing" else e["msg"]))
    return "; ".join(parts)


def validated(model: type[Model], raw: object, path: str | Path, key_prefix: str = "") -> Model:
    """``raw`` validated as ``model``, or an :class:`InputError` naming ``path`` and every key at fault.

    Parameters
    ----------
    model : type
        The pydantic model the data must match.
    raw : object
        The data as read (a dict from JSON, TOML or YAML).
    path : str or Path
        The file the data came from, named in the error.
    key_prefix : str, optional
        Dotted path of ``raw`` inside its file (``"csv."``), put before every key the error names.

    Returns
    -------
    pydantic.BaseModel
        The validated ``model`` instance.

    Raises
    ------
    InputError
        When ``raw`` does not match ``model`` (:func:`pydantic_problem` names every key).
    """
    from pydantic import ValidationError

    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise InputError(path, pydantic_problem(exc).replace("key '", f"key '{key_prefix}")) from None


def read_json_object(path: Path) -> dict:
    """A JSON file whose top level is an object, or a clear :class:`InputError`."""
    import json

    try:
        raw = json.loads(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(path, "not a UTF-8 text file") from None
    except json.JSONDecodeError as exc:
        raise InputError(path, f"not valid JSON: {exc.msg}", row=exc.lineno) from None
    if not isinstance(raw, dict):
        raise InputError(path, "expected a JSON object at the top level")
    return raw
