"""The driveline the simulator runs: components wired with the vehicle's data."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from benchkit.jit import python
from benchkit.sim import physics
from benchkit.sim.engine import RPM_TO_RADS, Engine
from benchkit.sim.oil import ThermalOil
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule
from benchkit.sim.torque_converter import TorqueConverter

#: CVT loss at the input side [N·m] as a function of (ratio, input speed [r/min], input torque [N·m])
CvtLoss = Callable[[float, float, float], float]

#: what the TCU does at standstill with the brake held (vehicle.json ``standstill.mode``)
STANDSTILL_MODES = ("drive", "neutral")


@dataclass(frozen=True)
class Standstill:
    """Standstill control: ``drive`` (the converter stalls against the held car) or ``neutral``
    (neutral-idle control: the forward clutch opens and the engine idles against
    ``drag_torque_nm`` at the converter pump) [N·m]."""

    mode: str = "drive"
    drag_torque_nm: float = 0.0

    def __post_init__(self):
        if self.mode not in STANDSTILL_MODES:
            raise ValueError(f"standstill mode must be one of {', '.join(STANDSTILL_MODES)}, not {self.mode!r}")
        if not (self.drag_torque_nm >= 0.0 and self.drag_torque_nm < 1e3):
            raise ValueError(f"standstill drag_torque_nm must be in [0, 1000) N·m, not {self.drag_torque_nm!r}")


@dataclass
class Driveline:
    """Everything the time loop needs; units in the names.

    ``cvt_loss`` is the map lookup (``benchkit.maps``), called with the CVT input torque, which
    is negative on overrun; the loss it returns is positive in both directions (VECTO convention).
    The simulator runs its tables (``benchkit.sim.compiled``), with the loss laws below.
    """

    def __post_init__(self):
        if self.oil_loss_law not in physics.OIL_LAWS:
            raise ValueError(f"unknown oil_loss_law {self.oil_loss_law!r}; available: {', '.join(physics.OIL_LAWS)}")
        if self.oil_loss_per_k != 0.0 and self.oil is None:
            raise ValueError("oil_loss_per_k needs an oil-temperature model (Driveline.oil)")

    name: str
    engine: Engine
    torque_converter: TorqueConverter
    road: RoadLoad
    cvt_loss: CvtLoss
    schedule: SpeedSchedule
    mass_kg: float
    wheel_radius_m: float
    final_drive_ratio: float
    ratio_min: float
    ratio_max: float
    j_engine_kgm2: float
    j_cvt_input_kgm2: float
    j_cvt_output_kgm2: float
    j_wheel_kgm2: float
    n_wheels: int = 4
    tcc_lock_kmh: float = 20.0
    tcc_unlock_kmh: float = 15.0
    ratio_rate_per_s: float = 1.0  # largest |di/dt| of the ratio controller [1/s]
    ratio_time_constant_s: float = 1.0  # the ratio follows its target first-order with this time constant [s]
    throttle_filter_s: float = 0.5  # the TCU reads the throttle through a first-order filter [s] (Eq. 46)
    fuel_density_kg_per_l: float = 0.745
    oil: ThermalOil | None = None  # oil-temperature model; None: not tracked (recorded as NaN)
    #: the loss's oil law (``physics.cvt_loss_nm``): k [1/K] and ref [°C]; needs ``oil``.
    #: ``oil_loss_law`` ``whole_loss``: loss x max(0, 1 + k (oil - ref)); ``no_load``:
    #: loss + k (oil - ref) x the map's loss at zero torque
    oil_loss_per_k: float = 0.0
    oil_loss_ref_c: float = 80.0
    oil_loss_law: str = "whole_loss"
    #: share of the way from the map's speed rule to the interpolated one [-] (diagnosis extension)
    loss_interp_weight: float = 0.0
    standstill: Standstill = field(default_factory=Standstill)
    notes: dict = field(default_factory=dict)

    @property
    def m_rot_out_kg(self) -> float:
        """Wheel-side rotating inertias as mass (Eq. 24, 35) [kg]."""
        return (
            self.j_cvt_output_kgm2 * self.final_drive_ratio**2 + self.n_wheels * self.j_wheel_kgm2
        ) / self.wheel_radius_m**2

    def peak_power_w(self) -> float:
        e = self.engine
        return max(t * n * RPM_TO_RADS for n, t in zip(e.speeds_rpm, e.max_torque_nm))

    def peak_torque_nm(self) -> float:
        return max(self.engine.max_torque_nm)

    def force_available_n(self, v_mps: float) -> float:
        """Wheel force at full pedal [N]: the driver's and the variogram's pedal scale
        (``benchkit.sim.physics.force_available_n``)."""
        return float(
            python(physics.force_available_n)(
                self.peak_power_w(),
                self.peak_torque_nm(),
                self.ratio_max,
                self.final_drive_ratio,
                self.wheel_radius_m,
                float(v_mps),
            )
        )
