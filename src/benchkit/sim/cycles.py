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
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from benchkit.io.cycle_csv import MAX_ABS_GRADE, read_cycle_table  # noqa: F401 - re-exported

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

_KMH_PER_MPS = 3.6
#: why ``Cycle.grade`` is an array wherever it is read (the field is Optional only for the constructor)
_GRADE_SET = "Cycle.__post_init__ replaces a grade of None by zeros"
#: tolerance [s] for times that should coincide (phase bounds, query times at the ends)
_TIME_TOL_S = 1e-9


def _frozen_array(values, what: str) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)  # always a copy, so the caller's array stays theirs
    if arr.ndim != 1:
        raise ValueError(f"{what} must be one-dimensional, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Cycle:
    """A driving cycle: vehicle speed and road grade against time.

    The arrays are stored as read-only float64 copies, so a ``Cycle`` can be shared (the
    bundled ones are cached). Equality is identity (``eq=False``): compare arrays explicitly.

    Parameters
    ----------
    name : str
        Short name, e.g. ``"wltc"`` or ``"udds:bag1"``.
    time_s : numpy.ndarray
        Sample times [s], strictly increasing, at least 2 samples. Usually start at 0.
    speed_kmh : numpy.ndarray
        Vehicle speed [km/h] at ``time_s``, finite and >= 0. Linear between samples.
    grade : numpy.ndarray or None, optional
        Road grade [rise/run, -] at ``time_s`` (0.05 = 5 % uphill); ``None`` means 0 throughout.
    phases : dict[str, tuple[float, float]], optional
        Named phases (bags): ``{name: (start_s, end_s)}`` in the cycle's time [s], inside its
        time range. Adjacent phases share their boundary time.
    source : str, optional
        Where the trace comes from, in words.

    Raises
    ------
    ValueError
        If the arrays disagree in length, are not finite, time is not strictly increasing,
        a speed is negative, or a phase lies outside the cycle.
    """

    name: str
    time_s: np.ndarray
    speed_kmh: np.ndarray
    grade: np.ndarray | None = None
    phases: dict[str, tuple[float, float]] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self):
        t = _frozen_array(self.time_s, "time_s")
        v = _frozen_array(self.speed_kmh, "speed_kmh")
        g = _frozen_array(np.zeros_like(t) if self.grade is None else self.grade, "grade")
        if not (len(t) == len(v) == len(g)):
            raise ValueError(
                f"cycle '{self.name}': time_s, speed_kmh and grade have lengths "
                f"{len(t)}, {len(v)}, {len(g)}; they must be equal"
            )
        if len(t) < 2:
            raise ValueError(f"cycle '{self.name}': needs at least 2 samples, got {len(t)}")
        for what, arr in (("time_s", t), ("speed_kmh", v), ("grade", g)):
            if not np.isfinite(arr).all():
                raise ValueError(f"cycle '{self.name}': {what} has non-finite values")
        if (np.diff(t) <= 0).any():
            k = int(np.argmax(np.diff(t) <= 0))
            raise ValueError(f"cycle '{self.name}': time_s is not strictly increasing ({t[k]:g} then {t[k + 1]:g} s)")
        if (v < 0).any():
            k = int(np.argmax(v < 0))
            raise ValueError(f"cycle '{self.name}': negative speed {v[k]:g} km/h at {t[k]:g} s")
        phases: dict[str, tuple[float, float]] = {}
        for pname, (a, b) in dict(self.phases).items():
            a, b = float(a), float(b)
            if not (t[0] - _TIME_TOL_S <= a < b <= t[-1] + _TIME_TOL_S):
                raise ValueError(
                    f"cycle '{self.name}': phase '{pname}' ({a:g}..{b:g} s) is not a "
                    f"non-empty span inside the cycle ({t[0]:g}..{t[-1]:g} s)"
                )
            phases[pname] = (a, b)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_kmh", v)
        object.__setattr__(self, "grade", g)
        object.__setattr__(self, "phases", phases)

    def __repr__(self) -> str:
        return (
            f"Cycle(name={self.name!r}, duration_s={self.duration_s:g}, "
            f"distance_km={self.distance_km:.3f}, samples={len(self.time_s)}, "
            f"phases={list(self.phases)})"
        )

    # -- summary values ------------------------------------------------------------------

    @property
    def duration_s(self) -> float:
        """Duration [s]: last sample time minus first."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_km(self) -> float:
        """Distance [km]: trapezoidal integral of speed over time (exact for the linear trace)."""
        return float(np.trapezoid(self.speed_kmh, self.time_s)) / 3600.0

    @property
    def speed_mps(self) -> np.ndarray:
        """Vehicle speed [m/s] at ``time_s`` (a new array)."""
        return self.speed_kmh / _KMH_PER_MPS

    @property
    def max_speed_kmh(self) -> float:
        """Highest speed [km/h]."""
        return float(self.speed_kmh.max())

    # -- evaluation ----------------------------------------------------------------------

    def _check_times(self, t: np.ndarray) -> None:
        t0, t1 = self.time_s[0], self.time_s[-1]
        bad = ~((t >= t0 - _TIME_TOL_S) & (t <= t1 + _TIME_TOL_S))
        if bad.any():
            raise ValueError(f"cycle '{self.name}': time {t[bad].flat[0]:g} s is outside the cycle ({t0:g}..{t1:g} s)")

    def speed_at(self, t_s):
        """Speed [km/h] at time(s) ``t_s`` [s], linear between samples.

        Parameters
        ----------
        t_s : float or array_like
            Time(s) [s] inside the cycle's time range.

        Returns
        -------
        float or numpy.ndarray
            Speed [km/h]; a float for a scalar ``t_s``, else an array of the same shape.

        Raises
        ------
        ValueError
            If a time is outside the cycle or not finite.
        """
        t = np.asarray(t_s, dtype=np.float64)
        self._check_times(t)
        v = np.interp(t, self.time_s, self.speed_kmh)
        return float(v) if v.ndim == 0 else v

    def grade_at(self, t_s):
        """Road grade [rise/run] at time(s) ``t_s`` [s], linear between samples.

        Parameters
        ----------
        t_s : float or array_like
            Time(s) [s] inside the cycle's time range.

        Returns
        -------
        float or numpy.ndarray
            Grade [-]; a float for a scalar ``t_s``, else an array of the same shape.
        """
        t = np.asarray(t_s, dtype=np.float64)
        self._check_times(t)
        assert self.grade is not None, _GRADE_SET
        g = np.interp(t, self.time_s, self.grade)
        return float(g) if g.ndim == 0 else g

    # -- derived cycles ------------------------------------------------------------------

    def window(self, start_s: float, end_s: float, name: str | None = None) -> Cycle:
        """The part of the cycle between two times, re-timed to start at 0 s.

        Samples strictly inside the window are kept; the two ends are added by linear
        interpolation where they fall between samples, so the distances of adjacent windows add
        up to the whole. Phases lying wholly inside the window are kept (shifted).

        Parameters
        ----------
        start_s, end_s : float
            Window [s] in the cycle's time, ``start_s < end_s``, inside the cycle.
        name : str, optional
            Name of the result; default ``"<name>[<start>..<end>]"``.

        Returns
        -------
        Cycle
        """
        a, b = float(start_s), float(end_s)
        if not a < b:
            raise ValueError(f"cycle '{self.name}': window start {a:g} s must be before end {b:g} s")
        self._check_times(np.array([a, b]))
        a = max(a, float(self.time_s[0]))
        b = min(b, float(self.time_s[-1]))
        t = self.time_s
        assert self.grade is not None, _GRADE_SET
        inner = (t > a + _TIME_TOL_S) & (t < b - _TIME_TOL_S)
        tt = np.concatenate(([a], t[inner], [b]))
        vv = np.interp(tt, t, self.speed_kmh)
        gg = np.interp(tt, t, self.grade)
        phases = {
            p: (s - a, e - a)
            for p, (s, e) in self.phases.items()
            if s >= a - _TIME_TOL_S and e <= b + _TIME_TOL_S and (s, e) != (a, b)
        }
        return Cycle(
            name=name or f"{self.name}[{a:g}..{b:g}]",
            time_s=tt - a,
            speed_kmh=vv,
            grade=gg,
            phases=phases,
            source=f"{self.source} ({a:g}..{b:g} s of '{self.name}')".strip(),
        )

    def phase(self, name: str) -> Cycle:
        """One named phase (bag) as a cycle of its own, re-timed to start at 0 s.

        Parameters
        ----------
        name : str
            A key of :attr:`phases`.

        Returns
        -------
        Cycle
            Named ``"<cycle>:<phase>"``; see :meth:`window` for how the ends are treated.

        Raises
        ------
        ValueError
            If the cycle has no phase of that name (the message lists the phases it has).
        """
        if name not in self.phases:
            have = ", ".join(self.phases) if self.phases else "none"
            raise ValueError(f"cycle '{self.name}' has no phase '{name}'; its phases: {have}")
        a, b = self.phases[name]
        return self.window(a, b, name=f"{self.name}:{name}")

    def resample(self, dt_s: float) -> Cycle:
        """The cycle sampled every ``dt_s`` seconds, linear between the original samples.

        The new grid starts at the first sample time; the last sample time is always included
        (so the duration is kept), even where the duration is not a multiple of ``dt_s``. Phases
        are kept unchanged (they are times, not sample indices).

        Parameters
        ----------
        dt_s : float
            Time step [s], > 0.

        Returns
        -------
        Cycle

        Raises
        ------
        ValueError
            If ``dt_s`` is not a positive finite number.
        """
        dt = float(dt_s)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"resample: dt_s must be a positive number of seconds, got {dt_s!r}")
        t0, t1 = float(self.time_s[0]), float(self.time_s[-1])
        n = int(math.floor((t1 - t0) / dt + 1e-9))
        tt = t0 + dt * np.arange(n + 1)
        tt = tt[tt < t1 - 1e-9 * max(1.0, dt)]
        tt = np.append(tt, t1)
        assert self.grade is not None, _GRADE_SET
        return replace(
            self,
            time_s=tt,
            speed_kmh=np.interp(tt, self.time_s, self.speed_kmh),
            grade=np.interp(tt, self.time_s, self.grade),
        )


def _concat(name: str, parts: list[tuple[Cycle, str | None]], source: str) -> Cycle:
    """Run cycles one after the other; each part's first sample merges with the previous last.

    ``parts`` pairs each cycle with the phase name it gets (``None`` keeps its own phases).
    """
    ts: list[np.ndarray] = []
    vs: list[np.ndarray] = []
    gs: list[np.ndarray] = []
    phases: dict[str, tuple[float, float]] = {}
    offset = 0.0
    for i, (c, pname) in enumerate(parts):
        t = c.time_s - c.time_s[0] + offset
        v, g = c.speed_kmh, c.grade
        assert g is not None, _GRADE_SET
        if i > 0:
            if not (math.isclose(v[0], vs[-1][-1]) and math.isclose(g[0], gs[-1][-1])):
                raise ValueError(
                    f"cannot join '{c.name}' to the previous part: speed {v[0]:g} vs {vs[-1][-1]:g} km/h at the seam"
                )
            t, v, g = t[1:], v[1:], g[1:]
        if pname is None:
            phases.update({p: (s - c.time_s[0] + offset, e - c.time_s[0] + offset) for p, (s, e) in c.phases.items()})
        else:
            phases[pname] = (offset, offset + c.duration_s)
        ts.append(t)
        vs.append(v)
        gs.append(g)
        offset += c.duration_s
    return Cycle(
        name=name,
        time_s=np.concatenate(ts),
        speed_kmh=np.concatenate(vs),
        grade=np.concatenate(gs),
        phases=phases,
        source=source,
    )


# -- user CSV ------------------------------------------------------------------------------


def read_cycle_csv(path: str | Path, name: str | None = None) -> Cycle:
    """Read a driving cycle from a CSV file.

    Columns (header row, comma-separated, any order, extra columns ignored):

    - ``time_s``: time [s], strictly increasing;
    - ``speed_kmh`` [km/h] or ``speed_mps`` [m/s] (exactly one of them), >= 0;
    - ``grade`` (optional): road grade [rise/run], 0.05 = 5 % uphill; 0 where absent.

    The trace is taken as linear between rows; at least 2 rows. Blank lines are skipped.
    Times are shifted so that the first row is at 0 s (as for every bundled cycle; the
    simulator counts time from 0).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    name : str, optional
        Name of the cycle; default the file name without ``.csv``.

    Returns
    -------
    Cycle
        With no phases; ``source`` is the path.

    Raises
    ------
    benchkit.io.errors.InputError
        For a missing or unreadable file, missing columns (the message names the columns
        found), a non-numeric or non-finite value, time not strictly increasing, a negative
        speed, a grade beyond +-0.5 (most likely percent), or fewer than 2 rows. ``row`` is the
        1-based data row (blank lines not counted), ``channel`` the column.
    """
    path = Path(path)
    t, speed_kmh, grade = read_cycle_table(path)
    stem = path.name[:-4] if path.name.lower().endswith(".csv") else path.name
    return Cycle(name=name or stem, time_s=t, speed_kmh=speed_kmh, grade=grade, source=str(path))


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
