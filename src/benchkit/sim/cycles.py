"""Driving cycles for the forward driveline simulator: bundled regulatory cycles and user CSVs.

A :class:`Cycle` is a speed trace [km/h] with road grade [rise/run] against time [s], plus
named phases (bags). The bundled cycles are registered by name in :data:`CYCLES`; get one
with :func:`get_cycle`::

    >>> from benchkit.sim.cycles import get_cycle
    >>> c = get_cycle("wltc")
    >>> round(c.duration_s), round(c.distance_km, 3)
    (1800, 23.266)
    >>> round(c.phase("low").distance_km, 3)
    3.095

The bundled cycles, their phases (bags), weights and sources are listed once, in the data
manifest ``benchkit/data/cycles/cycles.json`` beside the CSVs (byte-level provenance in
``PROVENANCE.md`` there): ``nedc`` (JRC CO2MPAS breakpoints, CVT profile; phases ``udc``,
``eudc``), ``udc``, ``eudc``, ``hwfet``, ``udds`` (``bag1``, ``bag2``), ``ftp75`` (UDDS then bag 1
again as hot-start ``bag3``; the engine-off soak is not in the trace; composite weights
:data:`FTP75_WEIGHTS`), ``us06``, ``wltc`` (class 3b: ``low``, ``medium``, ``high``,
``extra_high``), and ``const<v>`` for any integer v [km/h]: constant speed in the manner of GB/T
12545.1 (already at speed when the measurement starts, no ramp), for
:data:`CONST_DURATION_S` (benchkit's choice; at steady state the fuel per distance does not depend
on the length).

``get_cycle`` also takes the path of a user CSV (see :func:`read_cycle_csv`).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from benchkit.io.cycle_csv import MAX_ABS_GRADE, read_cycle_table  # noqa: F401 - re-exported
from benchkit.sim.cycle_trace import Cycle, read_cycle_csv
from benchkit.sim.cycle_trace import concat as _concat

__all__ = [
    "CYCLES",
    "Cycle",
    "CONST_DURATION_S",
    "FTP75_WEIGHTS",
    "WLTC_3B_PHASES",
    "get_cycle",
    "list_cycles",
    "read_cycle_csv",
    "register_cycle",
]


def _manifest() -> dict:
    import json

    return json.loads((resources.files("benchkit.data") / "cycles" / "cycles.json").read_text(encoding="utf-8"))


_MANIFEST = _manifest()
#: duration [s] of the constant-speed cycles (``const<v>``)
CONST_DURATION_S = float(_MANIFEST["constant"]["duration_s"])
#: EPA FTP-75 composite weights of the cold-start and hot-start tests [-]
FTP75_WEIGHTS = dict(_MANIFEST["cycles"]["ftp75"]["weights"])

# -- registry ------------------------------------------------------------------------------

#: bundled cycles: name -> function building the cycle (use :func:`get_cycle`)
CYCLES: dict[str, Callable[[], Cycle]] = {}

_CONST_RE = re.compile(r"const(\d+)")


def register_cycle(name: str) -> Callable[[Callable[[], Cycle]], Callable[[], Cycle]]:
    """Decorator: register a function of no arguments returning a :class:`Cycle` as ``name``.

    Parameters
    ----------
    name : str
        Lower-case name; must not be taken already.

    Raises
    ------
    ValueError
        If ``name`` is already registered.
    """

    def deco(fn: Callable[[], Cycle]) -> Callable[[], Cycle]:
        if name in CYCLES:
            raise ValueError(f"cycle '{name}' is already registered")
        CYCLES[name] = fn
        return fn

    return deco


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def list_cycles() -> list[str]:
    """Names of the registered cycles, sorted naturally (const60 before const120).

    ``const<v>`` works for any integer v [km/h] as well, and :func:`get_cycle` takes a CSV path.
    """
    return sorted(CYCLES, key=_natural_key)


def get_cycle(name: str | Path) -> Cycle:
    """A driving cycle by name, or from a CSV file.

    Parameters
    ----------
    name : str or pathlib.Path
        A registered name (see :func:`list_cycles`; case-insensitive), ``const<v>`` for a
        constant ``v`` km/h (integer), or a path ending in ``.csv`` (read with
        :func:`read_cycle_csv`).

    Returns
    -------
    Cycle
        The cycle: time [s], speed [km/h], grade and its named phases.

    Raises
    ------
    ValueError
        For an unknown name; the message lists the available names.
    benchkit.io.errors.InputError
        For a CSV path that cannot be used.
    """
    if isinstance(name, Path) or str(name).strip().lower().endswith(".csv"):
        return read_cycle_csv(Path(str(name).strip()))
    key = str(name).strip().lower()
    if key in CYCLES:
        return CYCLES[key]()
    m = _CONST_RE.fullmatch(key)
    if m:
        return _constant(int(m.group(1)))
    raise ValueError(
        f"unknown driving cycle '{name}'; available: {', '.join(list_cycles())}, "
        f"const<v> for a constant v km/h (integer, e.g. const80), or the path of a "
        f".csv file with time_s and speed_kmh or speed_mps"
    )


# -- bundled cycles ------------------------------------------------------------------------

_FASTSIM_SOURCE = _MANIFEST["fastsim_source"]


def _data_file(name: str):
    """A bundled cycle file, found without needing an ``__init__.py`` in ``data/cycles``."""
    res = resources.files("benchkit.data") / "cycles" / name
    if not res.is_file():
        raise FileNotFoundError(
            f"bundled cycle file benchkit/data/cycles/{name} is missing: the "
            f"package was installed without its data/cycles package data"
        )
    return res


@lru_cache(maxsize=None)
def _fastsim(file: str) -> Cycle:
    with resources.as_file(_data_file(file)) as p:
        c = read_cycle_csv(p)
    return replace(c, source=_FASTSIM_SOURCE.format(file=f"benchkit/data/cycles/{file}"))


@lru_cache(maxsize=None)
def _nedc_breakpoints(file: str) -> tuple[np.ndarray, np.ndarray, dict[str, tuple[float, float]]]:
    """Breakpoints (t [s], v [km/h]) with duplicated segment seams merged, and segment spans."""
    with _data_file(file).open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    seg = [r["segment"].strip() for r in rows]
    t = np.array([float(r["t_s"]) for r in rows])
    v = np.array([float(r["v_kmh"]) for r in rows])
    if (np.diff(t) < 0).any():
        raise ValueError(f"{file}: breakpoint times decrease")
    spans: dict[str, tuple[float, float]] = {}
    for s, ti in zip(seg, t):
        a, b = spans.get(s, (ti, ti))
        spans[s] = (min(a, ti), max(b, ti))
    dup = np.flatnonzero(np.diff(t) == 0)
    if not np.allclose(v[dup], v[dup + 1]):
        raise ValueError(f"{file}: a repeated breakpoint time has two different speeds")
    keep = np.ones(len(t), dtype=bool)
    keep[dup + 1] = False
    return t[keep], v[keep], spans


def _from_manifest(name: str, entry: dict) -> Cycle:
    """A bundled cycle as the manifest describes it."""
    if "phase_of" in entry:
        parent, phase = entry["phase_of"]
        return replace(get_cycle(parent).phase(phase), name=name)
    if "concat" in entry:
        parts = [
            (
                get_cycle(p[0]) if len(p) == 2 and p[1] is None else get_cycle(p[0]).phase(p[1]),
                p[-1] if len(p) == 3 else None,
            )
            for p in entry["concat"]
        ]
        src = entry["source"].format(udds_source=get_cycle("udds").source)
        return _concat(name, parts, source=src)
    file = entry["file"]
    if entry["format"] == "breakpoints":
        bt, bv, spans = _nedc_breakpoints(file)
        t = np.arange(bt[0], bt[-1] + 0.5, 1.0)
        phases = {}
        for pname, prefix in entry["phases_from_segments"].items():
            hit = [span for seg, span in spans.items() if seg.upper().startswith(prefix.upper())]
            phases[pname] = (min(a for a, _ in hit), max(b for _, b in hit))
        return Cycle(
            name=name, time_s=t, speed_kmh=np.interp(t, bt, bv), phases=phases, source=entry["source"].format(file=file)
        )
    phases = {p: (float(a), float(b)) for p, (a, b) in entry.get("phases", {}).items()}
    return replace(_fastsim(file), name=name, phases=phases)


def _manifest_builder(name: str, entry: dict) -> Callable[[], Cycle]:
    return lambda: _from_manifest(name, entry)


for _name, _entry in _MANIFEST["cycles"].items():
    register_cycle(_name)(_manifest_builder(_name, _entry))

#: WLTC class 3b phase boundaries [s] (UNECE GTR 15), from the manifest
WLTC_3B_PHASES = {p: (float(a), float(b)) for p, (a, b) in _MANIFEST["cycles"]["wltc"]["phases"].items()}


def _constant(speed_kmh: int) -> Cycle:
    """Constant ``speed_kmh`` for :data:`CONST_DURATION_S`, already at speed at 0 s, 1 Hz."""
    t = np.arange(0.0, CONST_DURATION_S + 0.5, 1.0)
    return Cycle(
        name=f"const{speed_kmh}",
        time_s=t,
        speed_kmh=np.full_like(t, float(speed_kmh)),
        source=_MANIFEST["constant"]["source"].format(speed=speed_kmh, duration=CONST_DURATION_S),
    )


def _constant_builder(speed_kmh: int) -> Callable[[], Cycle]:
    return lambda: _constant(speed_kmh)


for _v in _MANIFEST["constant"]["speeds_kmh"]:
    register_cycle(f"const{_v}")(_constant_builder(_v))
del _v, _name, _entry
