"""A driving cycle's trace: :class:`Cycle` (speed and grade against time, named phases), its
derived cycles (windows, phases, resampling, concatenation) and a user's cycle CSV.

The registry of bundled cycles is :mod:`benchkit.sim.cycles` (``get_cycle``), which re-exports
:class:`Cycle` and :func:`read_cycle_csv`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from benchkit.io.cycle_csv import read_cycle_table

__all__ = ["Cycle", "concat", "read_cycle_csv"]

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

    def _at(self, t_s, values: np.ndarray):
        t = np.asarray(t_s, dtype=np.float64)
        self._check_times(t)
        out = np.interp(t, self.time_s, values)
        return float(out) if out.ndim == 0 else out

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
        return self._at(t_s, self.speed_kmh)

    def grade_at(self, t_s):
        """Road grade [rise/run, -] at time(s) ``t_s`` [s], linear between samples (as
        :meth:`speed_at`: a float for a scalar time, ValueError outside the cycle)."""
        assert self.grade is not None, _GRADE_SET
        return self._at(t_s, self.grade)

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
            The window, its time [s] counted from ``start_s``.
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
            The same cycle (name, phases, every other field) with time [s], speed [km/h] and
            grade on the new grid.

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


def concat(name: str, parts: list[tuple[Cycle, str | None]], source: str) -> Cycle:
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
