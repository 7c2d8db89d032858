"""CVT ratio schedule i(u_a, alpha) (Eq. 46) from a target input-speed table.

A schedule is a table of target CVT input speed over vehicle speed [km/h] x throttle opening
alpha [%] (Eq. 46 as printed; the contract's ``cvt_schedule`` CSV; benchkit's generated
variogram), or x accelerator pedal [%] for a TCU keyed by pedal (``axis="pedal_pct"``; benchkit's
pedal is the demanded wheel force over the force available at full load,
``Driveline.force_available_n``). The target ratio follows from Eq. 4 with i_TC = 1 and is held
inside the ratio range (Eq. 16).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.tables import SCHEDULE_AXES, read_schedule_table
from benchkit.jit import python
from benchkit.sim import physics


@dataclass
class SpeedSchedule:
    """Target CVT input speed [r/min] on a grid of vehicle speed [km/h] x ``axis`` [%]."""

    vehicle_speeds_kmh: list[float]
    throttles_pct: list[float]  # the second axis: throttle opening alpha, or pedal (see ``axis``)
    input_speed_rpm: list[list[float]]  # rows: vehicle speeds
    source: str = "table"
    #: what the second axis is: the throttle opening alpha (Eq. 46) or the accelerator pedal
    axis: str = "throttle_pct"

    def __post_init__(self):
        if self.axis not in SCHEDULE_AXES:
            raise ValueError(f"schedule axis must be one of {', '.join(SCHEDULE_AXES)}, not {self.axis!r}")

    @cached_property
    def _arrays(self):
        return (
            np.asarray(self.vehicle_speeds_kmh, dtype=float),
            np.asarray(self.throttles_pct, dtype=float),
            np.ascontiguousarray(self.input_speed_rpm, dtype=float),
        )

    def target_input_speed(self, v_kmh: float, alpha_pct: float) -> float:
        """Target CVT input speed [r/min] (Eq. 46), bilinear in the table, held beyond its edges."""
        v, a, z = self._arrays
        return float(python(physics.bilinear)(v, a, z, float(v_kmh), float(alpha_pct)))

    def to_frame(self) -> pd.DataFrame:
        rows = [
            (v, t, self.input_speed_rpm[a][b])
            for a, v in enumerate(self.vehicle_speeds_kmh)
            for b, t in enumerate(self.throttles_pct)
        ]
        return pd.DataFrame(rows, columns=["vehicle_speed_kmh", self.axis, "input_speed_rpm"])


def read_schedule_csv(path: str | Path) -> SpeedSchedule:
    """A schedule CSV (``benchkit.io.tables.read_schedule_table``) as a :class:`SpeedSchedule`."""
    t = read_schedule_table(path)
    return SpeedSchedule(t.vehicle_speeds_kmh, t.axis_pct, t.input_speed_rpm, source=t.source, axis=t.axis)
