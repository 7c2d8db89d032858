"""One car builder: a :class:`~benchkit.sim.model.Driveline` from a car's stated attributes.

:class:`CarSpec` holds what a user knows about a car (mass, road load, engine size and power,
final drive and ratio range or N/V, wheel radius, and any measured maps) and checks each value
against a physical range; :func:`build_car` wires the driveline the simulator runs.

Assumptions where an attribute is not stated (each a field default, with its reason):

* engine: a measured :class:`~benchkit.sim.engine.Engine` if given, else the physical engine
  model :func:`benchkit.sim.engine_model.model_engine` from displacement, cylinders and rated
  power (Willans line with Chen–Flynn friction and throttle pumping; square bore/stroke).
* rated speed 6000 r/min: typical of current gasoline engines; it shapes the full-load curve only.
* accessory torque (Eq. 36) 4 N·m at 0 r/min to 10 N·m at 6000 r/min: alternator, water and
  oil pumps of a mid-size car (a few hundred watts at 1500 r/min).
* inertias: engine + torque-converter pump 0.20 kg·m² for a 2..3.5 L engine, CVT input 0.05,
  CVT output 0.08, 1.0 per wheel (a 17-inch wheel and tyre) [kg·m²].
* torque converter: benchkit's default characteristic with stall capacity K = 160
  r/min/sqrt(N·m) (``benchkit.sim.presets.default_torque_converter``).
* ratio range from N/V: the overdrive ratio i_min from N/V = 60 * 0.44704 / (2 pi r) * i0 * i,
  the underdrive ratio i_min x ``ratio_spread`` (7, the belt CVTs' typical coverage).
* TCC locks at 20 km/h and unlocks at 15 km/h (the paper's test car), idle 750 r/min, fuel cut
  at closed throttle above 1100 r/min, gasoline 0.745 kg/L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from benchkit.sim.engine import Engine
from benchkit.sim.engine_model import EngineModelCoefficients, model_engine
from benchkit.sim.model import CvtLoss, Driveline
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule

LBF_N = 4.4482216152605
MPH_KMH = 1.609344
MPH_MPS = 0.44704
ACCESSORY = ((0.0, 4.0), (6000.0, 10.0))
#: power of the wheels' demand that the engine must cover in :func:`check_power_for` (CVT,
#: torque converter and final drive together pass at least this fraction at full load)
DRIVELINE_EFFICIENCY_FULL_LOAD = 0.85
_PLACEHOLDER = SpeedSchedule([0.0, 1.0], [0.0, 100.0], [[1500.0, 1500.0], [1500.0, 1500.0]], "placeholder")


class CarSpecError(ValueError):
    """A car attribute outside its physical range; ``attribute`` names it."""

    def __init__(self, attribute: str, value, expected: str):
        self.attribute = attribute
        super().__init__(f"car attribute '{attribute}' = {value!r}: {expected}")


def road_load_from_epa(a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float) -> RoadLoad:
    """EPA target coefficients A [lbf], B [lbf/mph], C [lbf/mph²] -> F = f0 + f1 u + f2 u² [N], u km/h."""
    return RoadLoad(
        f0_n=a_lbf * LBF_N,
        f1_n_per_kmh=b_lbf_per_mph * LBF_N / MPH_KMH,
        f2_n_per_kmh2=c_lbf_per_mph2 * LBF_N / MPH_KMH**2,
    )


def overdrive_ratio(n_v_rpm_per_mph: float, final_drive_ratio: float, wheel_radius_m: float) -> float:
    """CVT ratio at the N/V ratio [rpm/mph]: N/V = 60 * 0.44704 / (2 pi r) * i0 * i."""
    return n_v_rpm_per_mph * 2.0 * math.pi * wheel_radius_m / (60.0 * MPH_MPS * final_drive_ratio)


#: (lowest, highest) accepted values of the numeric attributes; a value outside is an error
RANGES = {
    "mass_kg": (300.0, 5000.0),
    "rated_power_kw": (10.0, 800.0),
    "rated_speed_rpm": (2500.0, 12000.0),
    "displacement_l": (0.5, 8.5),
    "cylinders": (1, 16),
    "wheel_radius_m": (0.15, 0.6),
    "final_drive_ratio": (1.0, 10.0),
    "ratio_min": (0.2, 3.0),
    "ratio_max": (0.5, 6.0),
    "n_v_rpm_per_mph": (10.0, 100.0),
    "ratio_spread": (2.0, 12.0),
    "idle_speed_rpm": (400.0, 1500.0),
    "fuel_cutoff_rpm": (500.0, 3000.0),
    "fuel_density_kg_per_l": (0.6, 0.9),
    "stall_k": (50.0, 400.0),
}


@dataclass
class CarSpec:
    """A car from its stated attributes; unstated ones take the module's documented defaults.

    Parameters
    ----------
    name : label of the car
    mass_kg : test mass (curb + payload) [kg]
    road_load : coast-down road load F = f0 + f1 u + f2 u² [N], u in km/h
        (see :func:`road_load_from_epa` for EPA A/B/C)
    rated_power_kw : rated engine power [kW]
    displacement_l, cylinders : engine size [L] and cylinder count (for the engine model)
    final_drive_ratio : total ratio between CVT output and wheels [-]
    wheel_radius_m : dynamic rolling radius [m]
    ratio_min, ratio_max : CVT ratio range [-]; or give ``n_v_rpm_per_mph`` (and ``ratio_spread``)
    engine : a measured engine (maps); the engine model is used when ``None``
    engine_coefficients : the engine model's coefficients (default: the fitted ones)
    schedule : a ratio schedule; benchkit's optimal economic variogram when ``None``
    """

    name: str
    mass_kg: float
    road_load: RoadLoad
    rated_power_kw: float
    displacement_l: float
    cylinders: int
    final_drive_ratio: float
    wheel_radius_m: float
    ratio_min: float | None = None
    ratio_max: float | None = None
    n_v_rpm_per_mph: float | None = None
    ratio_spread: float = 7.0
    rated_speed_rpm: float = 6000.0
    stroke_m: float | None = None
    engine: Engine | None = None
    engine_coefficients: EngineModelCoefficients | None = None
    schedule: SpeedSchedule | None = None
    accessory: tuple[tuple[float, float], ...] = ACCESSORY
    idle_speed_rpm: float = 750.0
    fuel_cutoff_rpm: float = 1100.0
    fuel_density_kg_per_l: float = 0.745
    j_engine_kgm2: float = 0.20
    j_cvt_input_kgm2: float = 0.05
    j_cvt_output_kgm2: float = 0.08
    j_wheel_kgm2: float = 1.0
    n_wheels: int = 4
    tcc_lock_kmh: float = 20.0
    tcc_unlock_kmh: float = 15.0
    stall_k: float = 160.0
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in RANGES and v is not None:
                lo, hi = RANGES[f.name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                    raise CarSpecError(f.name, v, f"expected a number in [{lo:g}, {hi:g}]")
        if int(self.cylinders) != self.cylinders:
            raise CarSpecError("cylinders", self.cylinders, "expected a whole number")
        rl = self.road_load
        for key in ("f0_n", "f2_n_per_kmh2"):
            v = getattr(rl, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise CarSpecError(f"road_load.{key}", v, "expected a finite number >= 0")
        if not math.isfinite(rl.f1_n_per_kmh):
            raise CarSpecError("road_load.f1_n_per_kmh", rl.f1_n_per_kmh, "expected a finite number")
        if rl.force(100.0 / 3.6) <= 0:
            raise CarSpecError("road_load", rl, "the road load at 100 km/h must be positive")
        if self.ratio_min is None or self.ratio_max is None:
            if self.n_v_rpm_per_mph is None:
                raise CarSpecError("ratio_min", self.ratio_min, "give ratio_min and ratio_max, or n_v_rpm_per_mph")
            self.ratio_min = overdrive_ratio(self.n_v_rpm_per_mph, self.final_drive_ratio, self.wheel_radius_m)
            self.ratio_max = self.ratio_min * self.ratio_spread
        if not self.ratio_min < self.ratio_max:
            raise CarSpecError("ratio_min", self.ratio_min, f"must be below ratio_max {self.ratio_max!r}")
        if not self.tcc_unlock_kmh <= self.tcc_lock_kmh:
            raise CarSpecError(
                "tcc_unlock_kmh", self.tcc_unlock_kmh, f"must not exceed tcc_lock_kmh {self.tcc_lock_kmh!r}"
            )
        for key in ("j_engine_kgm2", "j_cvt_input_kgm2", "j_cvt_output_kgm2", "j_wheel_kgm2"):
            if not getattr(self, key) >= 0:
                raise CarSpecError(key, getattr(self, key), "expected an inertia >= 0 kg·m²")
        if self.stroke_m is not None and not 0.03 <= self.stroke_m <= 0.2:
            raise CarSpecError("stroke_m", self.stroke_m, "expected a stroke in [0.03, 0.2] m")


def required_power_kw(spec: CarSpec, cycle) -> float:
    """Largest wheel power [kW] the cycle asks of the car: (F_road + m a + grade) v, with the
    acceleration by central differences on the trace (rotating inertias not counted)."""
    import numpy as np

    t = np.asarray(cycle.time_s, dtype=float)
    v = np.asarray(cycle.speed_mps, dtype=float)
    a = np.gradient(v, t)
    grade = np.asarray(cycle.grade_at(t), dtype=float)
    f = np.array([spec.road_load.force(vi, gi, spec.mass_kg) for vi, gi in zip(v, grade)]) + spec.mass_kg * a
    return float(np.max(f * v)) / 1e3


def check_power_for(spec: CarSpec, cycle) -> None:
    """Raise :class:`CarSpecError` on ``rated_power_kw`` if the car cannot drive ``cycle``: its
    rated power times :data:`DRIVELINE_EFFICIENCY_FULL_LOAD` is below the cycle's peak demand."""
    need = required_power_kw(spec, cycle)
    if spec.rated_power_kw * DRIVELINE_EFFICIENCY_FULL_LOAD < need:
        raise CarSpecError(
            "rated_power_kw",
            spec.rated_power_kw,
            f"cycle '{cycle.name}' needs {need:.1f} kW at the wheels, more than "
            f"{100 * DRIVELINE_EFFICIENCY_FULL_LOAD:.0f} % of the rated power",
        )


def car_engine(spec: CarSpec) -> Engine:
    """The car's engine: the measured one, else the engine model from its attributes."""
    if spec.engine is not None:
        return spec.engine
    return model_engine(
        spec.displacement_l,
        int(spec.cylinders),
        spec.rated_power_kw,
        rated_speed_rpm=spec.rated_speed_rpm,
        stroke_m=spec.stroke_m,
        coefficients=spec.engine_coefficients,
        accessory=list(spec.accessory),
        fuel_cutoff_rpm=spec.fuel_cutoff_rpm,
        idle_speed_rpm=spec.idle_speed_rpm,
    )


def build_car(spec: CarSpec, cvt_loss: CvtLoss, *, cycles=()) -> Driveline:
    """The driveline of ``spec`` with ``cvt_loss`` (the CVT map lookup) in its CVT.

    ``cycles`` (``benchkit.sim.cycles.Cycle``): each is checked with :func:`check_power_for`
    first. The ratio schedule is ``spec.schedule``, else benchkit's generated variogram.
    """
    from benchkit.sim.presets import default_torque_converter, variogram_for

    for cycle in cycles:
        check_power_for(spec, cycle)
    engine = car_engine(spec)
    # CarSpec.__post_init__ sets both ends (from n_v_rpm_per_mph) or raises
    assert spec.ratio_min is not None and spec.ratio_max is not None
    dl = Driveline(
        name=spec.name,
        engine=engine,
        torque_converter=default_torque_converter(spec.stall_k),
        road=spec.road_load,
        cvt_loss=cvt_loss,
        schedule=_PLACEHOLDER,
        mass_kg=spec.mass_kg,
        wheel_radius_m=spec.wheel_radius_m,
        final_drive_ratio=spec.final_drive_ratio,
        ratio_min=float(spec.ratio_min),
        ratio_max=float(spec.ratio_max),
        j_engine_kgm2=spec.j_engine_kgm2,
        j_cvt_input_kgm2=spec.j_cvt_input_kgm2,
        j_cvt_output_kgm2=spec.j_cvt_output_kgm2,
        j_wheel_kgm2=spec.j_wheel_kgm2,
        n_wheels=spec.n_wheels,
        tcc_lock_kmh=spec.tcc_lock_kmh,
        tcc_unlock_kmh=spec.tcc_unlock_kmh,
        fuel_density_kg_per_l=spec.fuel_density_kg_per_l,
        notes={**spec.notes, "engine": "measured" if spec.engine is not None else "willans-model"},
    )
    dl.schedule = spec.schedule if spec.schedule is not None else variogram_for(dl)
    return dl


__all__ = [
    "CarSpec",
    "CarSpecError",
    "build_car",
    "car_engine",
    "check_power_for",
    "overdrive_ratio",
    "required_power_kw",
    "road_load_from_epa",
]
