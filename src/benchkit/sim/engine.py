"""Engine: torque from throttle (Eq. 1-3), accessory loss (Eq. 36), fuel flow (Eq. 5).

The methods call the simulator's own functions (``benchkit.sim.physics``): the numbers are the
time loop's.

References
----------
The paper: Eq. 1 (engine torque from throttle and speed), Eq. 2-3 (full-load and motoring
torque), Eq. 5 (fuel flow from the fuel map), Eq. 36 (accessory torque).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from benchkit.io.tables import EngineTables, read_engine_tables
from benchkit.jit import python
from benchkit.sim import physics
from benchkit.sim.physics import RPM_TO_RADS  # noqa: F401 - re-exported for the engine's users

#: lower heating value of gasoline [J/g], for the energy audit
GASOLINE_LHV_J_PER_G = 43_000.0


@dataclass(frozen=True)
class Engine(EngineTables):
    """An engine from its full-load, motoring and fuel maps (the tables of
    :class:`benchkit.io.tables.EngineTables`), with its accessory load and idle control.

    Parameters
    ----------
    speeds_rpm : list[float]
        Full-load / motoring speed axis [r/min]
    max_torque_nm : list[float]
        Full-load torque T_max(n) [N·m]
    motoring_torque_nm : list[float]
        Closed-throttle (motoring) torque T_M(n), negative [N·m] (Eq. 3)
    fuel_speeds_rpm, fuel_torques_nm : list[float]
        Axes of the fuel map [r/min], [N·m]
    fuel_g_per_s : list[list[float]]
        Fuel map on that grid, rows = speeds [g/s] (Eq. 5)
    accessory : list[tuple[float, float]]
        (speed [r/min], torque [N·m]) pairs of T_loss(n_e) (Eq. 36)
    fuel_cutoff_rpm : float, optional
        Fuel is cut at closed throttle above this speed [r/min]
    idle_speed_rpm : float, optional
        Idle set point [r/min]
    throttle_map : tuple, optional
        Optional (speeds [r/min], throttles [%], torque [N·m] rows = speeds), the
        engine's measured T_e(alpha, n) (Eq. 1; vehicle.json ``engine.throttle_map``); None: the
        contract's default, linear in throttle between motoring (0 %) and full load (100 %)
    """

    accessory: list[tuple[float, float]]
    fuel_cutoff_rpm: float = 1100.0
    idle_speed_rpm: float = 750.0
    throttle_map: tuple | None = None

    @property
    def max_speed_rpm(self) -> float:
        return self.speeds_rpm[-1]

    def throttle_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """T_e(alpha, n) as (speeds [r/min], throttles [%], torque [N·m], rows = speeds) (Eq. 1):
        the engine's throttle map, or the default two columns 0 % = T_M(n), 100 % = T_max(n)."""
        f = np.ascontiguousarray
        if self.throttle_map is not None:
            n, a, z = self.throttle_map
            return f(n, dtype=float), f(a, dtype=float), f(z, dtype=float)
        return (
            f(self.speeds_rpm, dtype=float),
            np.array([0.0, 100.0]),
            f(np.column_stack([self.motoring_torque_nm, self.max_torque_nm]), dtype=float),
        )

    @cached_property
    def _tables(self):
        a = np.asarray(self.accessory, dtype=float).reshape(-1, 2)
        f = np.ascontiguousarray
        return (
            f(self.speeds_rpm, dtype=float),
            f(self.max_torque_nm, dtype=float),
            f(self.motoring_torque_nm, dtype=float),
            f(a[:, 0]),
            f(a[:, 1]),
            f(self.fuel_speeds_rpm, dtype=float),
            f(self.fuel_torques_nm, dtype=float),
            f(self.fuel_g_per_s, dtype=float),
            self.throttle_table(),
        )

    def max_torque(self, n_rpm: float) -> float:
        """T_max(n) [N·m]."""
        n, tmax = self._tables[:2]
        return float(python(physics.interp1)(n, tmax, float(n_rpm)))

    def motoring_torque(self, n_rpm: float) -> float:
        """T_M(n) [N·m] (Eq. 3)."""
        n, tmot = self._tables[0], self._tables[2]
        return float(python(physics.interp1)(n, tmot, float(n_rpm)))

    def torque(self, throttle_pct: float, n_rpm: float) -> float:
        """T_e(alpha, n_e) [N·m] from the throttle map (Eq. 1; default linear between motoring and full load)."""
        n, a, z = self._tables[8]
        return float(python(physics.engine_torque_nm)(n, a, z, float(throttle_pct), float(n_rpm)))

    def throttle_for(self, torque_nm: float, n_rpm: float) -> float:
        """Throttle [%] that gives ``torque_nm`` at ``n_rpm``, held at 0..100 (inverse of Eq. 1)."""
        n, a, z = self._tables[8]
        return float(python(physics.throttle_for_torque)(n, a, z, float(torque_nm), float(n_rpm)))

    def accessory_torque(self, n_rpm: float) -> float:
        """T_loss(n_e) [N·m] (Eq. 36)."""
        _, _, _, a_n, a_t = self._tables[:5]
        return float(python(physics.interp1)(a_n, a_t, float(n_rpm)))

    def fuel_rate(self, n_rpm: float, torque_nm: float, throttle_pct: float) -> float:
        """Fuel flow [g/s] (Eq. 5), bilinear in the map, clamped at its edges; 0 on overrun cut-off."""
        fs, ft, fz = self._tables[5:8]
        return float(
            python(physics.fuel_rate_gps)(
                fs, ft, fz, float(self.fuel_cutoff_rpm), float(n_rpm), float(torque_nm), float(throttle_pct)
            )
        )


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

    return replace(
        engine,
        max_torque_nm=[scale * t for t in engine.max_torque_nm],
        motoring_torque_nm=[scale * t for t in engine.motoring_torque_nm],
        fuel_torques_nm=[scale * t for t in engine.fuel_torques_nm],
        fuel_g_per_s=[[scale * z for z in row] for row in engine.fuel_g_per_s],
    )


def engine_from_files(
    fuel_map: Path, full_load: Path, accessory: list, fuel_cutoff_rpm: float, idle_speed_rpm: float
) -> Engine:
    """Build an :class:`Engine` from the contract's CSVs (vehicle.json ``engine``).

    The fuel map must be a full grid (every speed with every torque). The full-load file needs
    ``speed_rpm, max_torque_nm, motoring_torque_nm`` (motoring negative).
    """
    t = read_engine_tables(fuel_map, full_load)
    return Engine(
        **asdict(t),
        accessory=[(float(a), float(b)) for a, b in accessory],
        fuel_cutoff_rpm=fuel_cutoff_rpm,
        idle_speed_rpm=idle_speed_rpm,
    )
