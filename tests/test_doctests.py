"""The examples in benchkit's docstrings (``>>>``) run and give what they show.

Collected here rather than with ``--doctest-modules`` so that every module is imported once,
by its package name (``benchkit.reduce`` is a namespace package, which pytest's own doctest
collection would import a second time under a top-level name).
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
MODULES = sorted(
    ".".join(p.relative_to(SRC).with_suffix("").parts)
    for p in (SRC / "benchkit").rglob("*.py")
    if ">>>" in p.read_text(encoding="utf-8")
)


def test_some_docstrings_have_examples():
    assert "benchkit.sim.cycles" in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has '>>>' but no example doctest could find"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (output above)"
