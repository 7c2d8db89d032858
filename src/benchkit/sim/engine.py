"""Engine: torque from throttle (Eq. 1-3), accessory loss (Eq. 36), fuel flow (Eq. 5).

Scalar methods are written for the simulator's time loop (plain floats, ``bisect`` on short
axis lists, no numpy dispatch per call); array versions are not needed there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.errors import InputError
from benchkit.sim.interp import bilinear, interp1

RPM_TO_RADS = np.pi / 30.0
#: lower heating value of gasoline [J/g], for the energy audit
GASOLINE_LHV_J_PER_G = 43_000.0


@dataclass
class Engine:
    """An engine from its full-load, motoring and fuel maps.

    Parameters
    ----------
    speeds_rpm : full-load / motoring speed axis [r/min]
    max_torque_nm : full-load torque T_max(n) [N·m]
    motoring_torque_nm : closed-throttle (motoring) torque T_M(n), negative [N·m] (Eq. 3)
    fuel_speeds_rpm, fuel_torques_nm : axes of the fuel map [r/min], [N·m]
    fuel_g_per_s : fuel map on that grid, rows = speeds [g/s] (Eq. 5)
    accessory : (speed [r/min], torque [N·m]) pairs of T_loss(n_e) (Eq. 36)
    fuel_cutoff_rpm : fuel is cut at closed throttle above this speed [r/min]
    idle_speed_rpm : idle set point [r/min]
    """

    speeds_rpm: list[float]
    max_torque_nm: list[float]
    motoring_torque_nm: list[float]
    fuel_speeds_rpm: list[float]
    fuel_torques_nm: list[float]
    fuel_g_per_s: list[list[float]]
    accessory: list[tuple[float, float]]
    fuel_cutoff_rpm: float = 1100.0
    idle_speed_rpm: float = 750.0

    @property
    def max_speed_rpm(self) -> float:
        return self.speeds_rpm[-1]

    def max_torque(self, n_rpm: float) -> float:
        return interp1(self.speeds_rpm, self.max_torque_nm, n_rpm)

    def motoring_torque(self, n_rpm: float) -> float:
        return interp1(self.speeds_rpm, self.motoring_torque_nm, n_rpm)

    def torque(self, throttle_pct: float, n_rpm: float) -> float:
        """T_e(alpha, n_e) [N·m]: linear between motoring and full load (Eq. 1, 3)."""
        tm = self.motoring_torque(n_rpm)
        return tm + throttle_pct / 100.0 * (self.max_torque(n_rpm) - tm)

    def throttle_for(self, torque_nm: float, n_rpm: float) -> float:
        """Throttle [%] that gives ``torque_nm`` at ``n_rpm``, clipped to 0..100 (inverse of Eq. 1)."""
        tm = self.motoring_torque(n_rpm)
        span = self.max_torque(n_rpm) - tm
        return min(100.0, max(0.0, 100.0 * (torque_nm - tm) / span))

    def accessory_torque(self, n_rpm: float) -> float:
        """T_loss(n_e) [N·m] (Eq. 36)."""
        xs = [a for a, _ in self.accessory]
        ys = [b for _, b in self.accessory]
        return interp1(xs, ys, n_rpm)

    def fuel_rate(self, n_rpm: float, torque_nm: float, throttle_pct: float) -> float:
        """Fuel flow [g/s] (Eq. 5), bilinear in the map, clamped at its edges; 0 on overrun cut-off."""
        if throttle_pct <= 0.0 and n_rpm > self.fuel_cutoff_rpm:
            return 0.0
        return bilinear(self.fuel_speeds_rpm, self.fuel_torques_nm, self.fuel_g_per_s, n_rpm, torque_nm)


def scale_engine(engine: Engine, scale: float) -> Engine:
    """The engine scaled by ``scale`` in torque, speeds kept, applied to any engine (the
    ``paper-car`` preset's torque scaling, without its rebuilt friction curve and Willans
    extension: here the engine's own curves are scaled).

    T_max' = s T_max, T_M' = s T_M (friction scales with displacement), and the fuel map
    fuel'(n, T') = s fuel(n, T'/s): the same BSFC at the same relative load. Accessory torque,
    idle and cut-off speeds are kept.
    """
    if not scale > 0:
        raise ValueError(f"engine scale must be > 0, got {scale:g}")
    from dataclasses import replace

    return replace(engine, max_torque_nm=[scale * t for t in engine.max_torque_nm],
                   motoring_torque_nm=[scale * t for t in engine.motoring_torque_nm],
                   fuel_torques_nm=[scale * t for t in engine.fuel_torques_nm],
                   fuel_g_per_s=[[scale * z for z in row] for row in engine.fuel_g_per_s])


def _read_csv(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(path, f"unreadable CSV: {exc}") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise InputError(path, f"columns {missing} are missing; found {list(df.columns)}", channel=missing[0])
    bad = df[list(columns)].apply(pd.to_numeric, errors="coerce").isna().any(axis=1)
    if bad.any():
        raise InputError(path, "a value is empty or not a number", row=int(np.flatnonzero(bad)[0]) + 1)
    return df


def engine_from_files(fuel_map: Path, full_load: Path, accessory: list, fuel_cutoff_rpm: float,
                      idle_speed_rpm: float) -> Engine:
    """Build an :class:`Engine` from the contract's CSVs (vehicle.json ``engine``).

    The fuel map must be a full grid (every speed with every torque). The full-load file needs
    ``speed_rpm, max_torque_nm, motoring_torque_nm`` (motoring negative).
    """
    fl = _read_csv(full_load, ("speed_rpm", "max_torque_nm", "motoring_torque_nm")).sort_values("speed_rpm")
    if (fl["motoring_torque_nm"] > 0).any():
        raise InputError(full_load, "motoring_torque_nm must be zero or negative", channel="motoring_torque_nm")
    fm = _read_csv(fuel_map, ("speed_rpm", "torque_nm", "fuel_g_per_s"))
    grid = fm.pivot_table(index="speed_rpm", columns="torque_nm", values="fuel_g_per_s", aggfunc="mean")
    if grid.isna().any().any():
        raise InputError(fuel_map, "the fuel map is not a full grid: some speed x torque cells are missing")
    return Engine(
        speeds_rpm=fl["speed_rpm"].astype(float).tolist(), max_torque_nm=fl["max_torque_nm"].astype(float).tolist(),
        motoring_torque_nm=fl["motoring_torque_nm"].astype(float).tolist(),
        fuel_speeds_rpm=grid.index.astype(float).tolist(), fuel_torques_nm=grid.columns.astype(float).tolist(),
        fuel_g_per_s=grid.to_numpy(float).tolist(), accessory=[(float(a), float(b)) for a, b in accessory],
        fuel_cutoff_rpm=fuel_cutoff_rpm, idle_speed_rpm=idle_speed_rpm)
