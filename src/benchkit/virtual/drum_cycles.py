"""Speed traces the virtual drum drives, read from the bundled cycle files with this module's own reader.

``nedc`` from its breakpoints (linear, sampled at 1 Hz), ``udc`` (0..780 s) and ``eudc``
(780..1180 s) its phases; ``hwfet``, ``udds``, ``us06``, ``wltc`` from their 1 Hz files
(``time_s, speed_mps``); ``ftp75`` = UDDS then its first 505 s again; ``const<v>``: v km/h
held for :data:`CONST_DURATION_S` from the start (the car is at speed when the test starts,
GB/T 12545.1).
"""

from __future__ import annotations

import csv
import re
from functools import cache
from importlib import resources

import numpy as np

#: length of a constant-speed test [s] (the contract asks for at least 300 s)
CONST_DURATION_S = 600.0
_FILES = {"hwfet": "hwfet.csv", "udds": "udds.csv", "us06": "us06.csv", "wltc": "wltc_3b.csv"}


def _rows(name: str) -> list[dict[str, str]]:
    with (resources.files("benchkit.data") / "cycles" / name).open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@cache
def _nedc() -> tuple[np.ndarray, np.ndarray]:
    rows = _rows("nedc_cvt_breakpoints.csv")
    t = np.array([float(r["t_s"]) for r in rows])
    v = np.array([float(r["v_kmh"]) for r in rows])
    keep = np.concatenate([[True], np.diff(t) > 0])  # a segment seam repeats its breakpoint
    grid = np.arange(0.0, t[-1] + 0.5, 1.0)
    return grid, np.interp(grid, t[keep], v[keep])


@cache
def trace(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(time [s] from 0, speed [km/h]) of a cycle name the drum knows; ValueError otherwise."""
    key = name.strip().lower()
    m = re.fullmatch(r"const(\d+)", key)
    if m:
        t = np.arange(0.0, CONST_DURATION_S + 0.5, 1.0)
        return t, np.full_like(t, float(m.group(1)))
    if key == "nedc":
        return _nedc()
    if key in ("udc", "eudc"):
        t, v = _nedc()
        sel = (t <= 780.0) if key == "udc" else (t >= 780.0)
        return t[sel] - t[sel][0], v[sel]
    if key in _FILES:
        rows = _rows(_FILES[key])
        return np.array([float(r["time_s"]) for r in rows]), np.array([float(r["speed_mps"]) * 3.6 for r in rows])
    if key == "ftp75":
        t, v = trace("udds")
        bag3 = t <= 505.0
        return np.concatenate([t, t[-1] + t[bag3][1:]]), np.concatenate([v, v[bag3][1:]])  # one seam sample
    raise ValueError(
        f"the virtual drum has no cycle '{name}'; it drives nedc, udc, eudc, hwfet, udds, ftp75, "
        f"us06, wltc and const<v>"
    )
