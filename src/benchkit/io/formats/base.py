"""What a log-format reader returns, and the registry entry that names a format."""

from __future__ import annotations

import logging
import sys
import threading
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeAlias

import numpy as np
import pyarrow as pa


@dataclass
class Series:
    """One channel with its own time stamps, as the file holds it."""

    time_s: np.ndarray  # [s]
    values: np.ndarray
    unit: str | None  # the file's unit string; None where it states none


class TimedLog(Protocol):
    """A file whose channels carry their own time bases (MDF4 channel groups, TDMS waveforms)."""

    def names(self) -> list[str]:
        """Every channel name in the file, for messages."""

    def get(self, name: str, group: str | None) -> Series | None:
        """The channel ``name`` (in ``group`` where given); None when absent. Raises
        :class:`~benchkit.io.errors.InputError` for an absent group or an ambiguous name."""

    def get_many(self, requests: list[tuple[str, str | None]]) -> list[Series | None]:
        """:meth:`get` of several ``(name, group)`` at once (a reader may read them in one pass)."""


#: a reader's result: a table whose columns share one time column, or a TimedLog
RawLog: TypeAlias = "pa.Table | TimedLog"


@dataclass(frozen=True)
class LogFormat:
    """A run-log format: how to recognise it and how to read it.

    ``signature``: the bytes every file of the format starts with (None for text formats,
    which are chosen by extension). ``read(path, data, source)`` gets the file's bytes and the
    campaign's :class:`~benchkit.io.channel_map.LogSource`.
    """

    name: str
    extensions: tuple[str, ...]
    signature: bytes | None
    read: Callable[[Path, bytes, object], RawLog]


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name where it has none), for one-line errors."""
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


class _QuietFilter(logging.Filter):
    """Drops a library's log records below CRITICAL while one of its files is read (``depth`` > 0)."""

    def __init__(self) -> None:
        super().__init__()
        self.depth = 0
        self.lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        return self.depth == 0 or record.levelno >= logging.CRITICAL


#: logger name -> its filter and the number of loggers there were when it was last installed
_QUIET: dict[str, tuple[_QuietFilter, int]] = {}


def _quiet_filter(logger: str) -> _QuietFilter:
    """The filter of ``logger``, on it and on every logger below it (``nptdms.reader``, which has
    handlers of its own); installed once, and again on loggers created since."""
    manager = logging.Logger.manager
    known, n = _QUIET.get(logger, (None, -1))
    if known is not None and n == len(manager.loggerDict):
        return known
    flt = known or _QuietFilter()
    prefix = logger + "."
    for name in [logger, *(x for x in list(manager.loggerDict) if x.startswith(prefix))]:
        log = logging.getLogger(name)
        if flt not in log.filters:
            log.addFilter(flt)
    _QUIET[logger] = (flt, len(manager.loggerDict))
    return flt


@contextmanager
def quiet_library(logger: str, module_prefix: str):
    """Silence a reader library while it reads one file: its log records below CRITICAL, and the
    exceptions its half-built objects raise from ``__del__`` after a failed read (the failure
    itself reaches the user as an :class:`~benchkit.io.errors.InputError`).

    The records are dropped by a :class:`logging.Filter` installed once on the library's loggers,
    not by changing their level (``Logger.setLevel`` clears the cache of every logger: a cost
    per file read). The library's own level and handlers are left as the user set them.

    Parameters
    ----------
    logger : str
        The library's logger (``asammdf``); the loggers below it are silenced too.
    module_prefix : str
        The start of the module name of the library's classes whose ``__del__`` exceptions are
        dropped (``asammdf``).
    """
    flt = _quiet_filter(logger)
    hook = sys.unraisablehook

    def unraisable(u):
        if getattr(getattr(u, "object", None), "__module__", "").startswith(module_prefix):
            return
        hook(u)

    with flt.lock:
        flt.depth += 1
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        sys.unraisablehook = hook
        with flt.lock:
            flt.depth -= 1
