"""Reader libraries are quiet while they read a file, and only then.

asammdf and npTDMS log and raise from ``__del__`` when a file is damaged; the user gets one
:class:`InputError` naming the file instead. ``quiet_library`` drops their log records below
CRITICAL with a filter (the loggers' levels, the user's setting, are left alone) and their
``__del__`` exceptions, for the time of the read.
"""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest

from benchkit.io.errors import InputError
from benchkit.io.formats.base import quiet_library
from benchkit.io.run_log import read_run_log


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.seen: list[tuple[str, int]] = []

    def emit(self, record):
        self.seen.append((record.name, record.levelno))


@pytest.fixture
def records():
    """A handler on asammdf's and npTDMS's loggers, each at DEBUG (as a user debugging a rig may set them)."""
    import asammdf  # noqa: F401 - the libraries' loggers exist once imported
    import nptdms  # noqa: F401

    h = _Records()
    names = ["asammdf", "nptdms.reader"]
    saved = [(logging.getLogger(n), logging.getLogger(n).level) for n in names]
    for log, _ in saved:
        log.setLevel(logging.DEBUG)
        log.addHandler(h)
    yield h
    for log, level in saved:
        log.removeHandler(h)
        log.setLevel(level)


def test_records_below_critical_dropped_only_while_reading(records):
    log = logging.getLogger("asammdf")
    with quiet_library("asammdf", "asammdf"):
        assert log.level == logging.DEBUG  # the user's level is not changed
        log.warning("inside")
        log.error("inside")
        log.critical("inside")
    log.warning("after")
    assert records.seen == [("asammdf", logging.CRITICAL), ("asammdf", logging.WARNING)]


def test_nested_reads_stay_quiet_until_the_outer_one_ends(records):
    log = logging.getLogger("asammdf")
    with quiet_library("asammdf", "asammdf"):
        with quiet_library("asammdf", "asammdf"):
            pass
        log.error("outer read, after the inner one")
    log.error("after")
    assert records.seen == [("asammdf", logging.ERROR)]


def test_loggers_below_the_library_are_quiet_too(records):
    # npTDMS logs on one logger per module (nptdms.reader, ...), each with a handler of its own
    with quiet_library("nptdms", "nptdms"):
        logging.getLogger("nptdms.reader").warning("inside")
    logging.getLogger("nptdms.reader").warning("after")
    assert records.seen == [("nptdms.reader", logging.WARNING)]


def _raising_del(module: str):
    def __del__(self):
        raise AttributeError("half-built")

    __del__.__module__ = module  # what the hook is given: the __del__ function, named by its module
    return type("Block", (), {"__del__": __del__, "__module__": module})


def test_del_exceptions_of_the_library_only_are_dropped(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))
    lib, other = _raising_del("asammdf.blocks.mdf_v4"), _raising_del("somewhere.else")
    with quiet_library("asammdf", "asammdf"):
        a, b = lib(), other()
        del a, b
    assert seen == [AttributeError]  # the other module's exception still reaches the hook
    c = lib()
    del c
    assert seen == [AttributeError, AttributeError]  # after the read: the library's too


def test_a_corrupt_mdf_file_is_one_error_and_silence(tmp_path, capfd, monkeypatch):
    from asammdf import MDF, Signal

    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: unraisable.append(u))
    t = np.arange(200) / 20.0
    m = MDF(version="4.10")
    m.append([Signal(1000.0 + 0 * t, t, name="input_speed_rpm", unit="rpm")], common_timebase=True)
    m.save(tmp_path / "r.mf4", overwrite=True)
    m.close()
    data = (tmp_path / "r.mf4").read_bytes()
    for name, damaged in (("half", data[: len(data) // 2]), ("zeros", data[:64] + bytes(len(data) - 64))):
        (tmp_path / f"{name}.mf4").write_bytes(damaged)
        with pytest.raises(InputError, match="unreadable MDF") as err:
            read_run_log(tmp_path / f"{name}.mf4", "input_equipment", 20.0)
        assert "0x" not in str(err.value)  # no memory address: the same reason on every run
    out, errors = capfd.readouterr()
    assert (out, errors) == ("", "")
    assert unraisable == []
