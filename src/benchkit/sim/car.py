"""One car builder: every :class:`~benchkit.sim.model.Driveline` is built here, from a :class:`CarSpec`.

:class:`CarSpec` holds what is known about a car: a data sheet's attributes (mass, road load,
engine size and power, final drive and ratio range or N/V, wheel radius; the fleet's generic
cars), or a ``vehicle.json`` read by :func:`benchkit.sim.build.car_spec` (a user's car, and the
bundled paper car, ``benchkit/data/vehicles/paper-car/``); :func:`build_car` wires the driveline
the simulator runs. Nothing else constructs a ``Driveline``.

Assumptions where an attribute is not stated (each a field default, with its reason):

* engine: a measured :class:`~benchkit.sim.engine.Engine` if given, else the engine choice
  ``engine_option`` (:data:`benchkit.sim.engines.ENGINE_OPTIONS`; default ``engine-model``:
  :func:`benchkit.sim.engine_model.model_engine` from displacement, cylinders and rated power,
  Willans line with Chen–Flynn friction and throttle pumping, square bore/stroke).
* rated speed 6000 r/min: typical of current gasoline engines; it shapes the full-load curve only.
* accessory torque (Eq. 36) 4 N·m at 0 r/min to 10 N·m at 6000 r/min: alternator, water and
  oil pumps of a mid-size car (a few hundred watts at 1500 r/min).
* inertias: engine + torque-converter pump 0.20 kg·m² for a 2..3.5 L engine, CVT input 0.05,
  CVT output 0.08, 1.0 per wheel (a 17-inch wheel and tyre) [kg·m²].
* torque converter: benchkit's default characteristic with stall capacity K = 160
  r/min/sqrt(N·m) (:func:`benchkit.sim.presets.default_torque_converter`).
* ratio range from N/V: the overdrive ratio i_min from N/V = 60 * 0.44704 / (2 pi r) * i0 * i,
  the underdrive ratio i_min x ``ratio_spread`` (7, the belt CVTs' typical coverage).
* TCC locks at 20 km/h and unlocks at 15 km/h (the paper's test car), idle 750 r/min, fuel cut
  at closed throttle above 1100 r/min, gasoline 0.745 kg/L; standstill in drive.

References
----------
Eq. 1-36 of the paper (the driveline the spec parameterises); Eq. 36 (accessory torque);
Eq. 47 (road load F = f0 + f1 u + f2 u²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from benchkit.sim.datasheet import LBF_N, MPH_KMH, MPH_MPS, overdrive_ratio, road_load_from_epa  # noqa: F401
from benchkit.sim.engine import Engine
from benchkit.sim.engine_model import EngineModelCoefficients, model_engine
from benchkit.sim.engines import engine_option, scaled_map_engine
from benchkit.sim.model import CvtLoss, Driveline, Standstill
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule
from benchkit.sim.torque_converter import TorqueConverter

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


#: (lowest, highest) accepted values of the numeric attributes of a car from a data sheet
#: (``limits="passenger-car"``); a value outside is an error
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
#: the attributes the engine choices are made from (checked against :data:`RANGES` whenever the
#: engine is not a measured one, whatever ``limits`` says: the engine model's valid range)
ENGINE_ATTRIBUTES = ("rated_power_kw", "rated_speed_rpm", "displacement_l", "cylinders")
#: the attributes of a :class:`CarSpec` its :class:`~benchkit.sim.model.Driveline` takes as they are
_AS_STATED = (
    "name",
    "mass_kg",
    "wheel_radius_m",
    "final_drive_ratio",
    "j_engine_kgm2",
    "j_cvt_input_kgm2",
    "j_cvt_output_kgm2",
    "j_wheel_kgm2",
    "n_wheels",
    "tcc_lock_kmh",
    "tcc_unlock_kmh",
    "fuel_density_kg_per_l",
    "standstill",
)
#: how a spec's numbers are checked: ``passenger-car`` against :data:`RANGES` (a data sheet's
#: attributes), ``data-contract`` by the ``vehicle.json`` reader already (``benchkit.io.vehicle``,
#: the contract's wider plausible ranges: a truck's vehicle.json reads as before)
LIMITS = ("passenger-car", "data-contract")


@dataclass(kw_only=True)
class CarSpec:
    """A car from its stated attributes; unstated ones take the module's documented defaults.

    Parameters
    ----------
    name : str
        Label of the car (the forecast's output folder).
    mass_kg : float
        Test mass (curb + payload) [kg].
    road_load : RoadLoad
        Coast-down road load F = f0 + f1 u + f2 u² [N], u in km/h (Eq. 47 form; see
        :func:`road_load_from_epa` for EPA A/B/C).
    final_drive_ratio : float
        Total ratio between CVT output and wheels [-].
    wheel_radius_m : float
        Dynamic rolling radius [m].
    rated_power_kw : float, optional
        Rated engine power [kW]; needed unless ``engine`` is given.
    displacement_l : float, optional
        Displacement [L] (engine model; scaled map sized by displacement).
    cylinders : int, optional
        Cylinder count (engine model).
    ratio_min, ratio_max : float, optional
        CVT ratio range [-]; or give ``n_v_rpm_per_mph`` [rpm/mph] (and ``ratio_spread`` [-]).
    engine : Engine, optional
        A measured engine (maps); the engine choice ``engine_option`` is made when None.
    engine_option : str
        Key of :data:`benchkit.sim.engines.ENGINE_OPTIONS` (``engine-model``,
        ``engine-model-saturn``, ``scaled-map``).
    engine_coefficients : EngineModelCoefficients, optional
        The engine model's coefficients instead of the option's (e.g. the fleet's friction scan).
    scaled_map_sizing : str
        ``scaled-map`` only: ``displacement`` or ``power`` (:data:`benchkit.sim.engines.SCALED_MAP_SIZING`).
    torque_converter : TorqueConverter, optional
        The car's converter; benchkit's default scaled to ``stall_k`` [r/min/sqrt(N·m)] when None.
    standstill : Standstill
        What the TCU does at standstill (drive or neutral idle).
    schedule : SpeedSchedule, optional
        A ratio schedule; benchkit's optimal economic variogram when None.
    limits : str
        How the numbers are checked (:data:`LIMITS`).
    notes : dict
        Free labels carried to ``Driveline.notes`` (preset, engine option, source file).
    """

    name: str
    mass_kg: float
    road_load: RoadLoad
    final_drive_ratio: float
    wheel_radius_m: float
    rated_power_kw: float | None = None
    displacement_l: float | None = None
    cylinders: int | None = None
    ratio_min: float | None = None
    ratio_max: float | None = None
    n_v_rpm_per_mph: float | None = None
    ratio_spread: float = 7.0
    rated_speed_rpm: float = 6000.0
    stroke_m: float | None = None
    engine: Engine | None = None
    engine_option: str = "engine-model"
    engine_coefficients: EngineModelCoefficients | None = None
    scaled_map_sizing: str = "displacement"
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
    torque_converter: TorqueConverter | None = None
    standstill: Standstill = field(default_factory=Standstill)
    limits: str = "passenger-car"
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.limits not in LIMITS:
            raise ValueError(f"unknown limits {self.limits!r}; available: {', '.join(LIMITS)}")
        if self.limits == "passenger-car":
            self._check_ranges()
        if self.engine is None:
            self._check_engine_attributes()
        if self.cylinders is not None and int(self.cylinders) != self.cylinders:
            raise CarSpecError("cylinders", self.cylinders, "expected a whole number")
        if self.limits == "passenger-car":
            self._check_road_load()
        self._check_consistency()

    def _check_ranges(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in RANGES and v is not None:
                _in_range(f.name, v)

    def _check_engine_attributes(self) -> None:
        try:
            engine_option(self.engine_option)
        except ValueError as exc:
            raise CarSpecError("engine_option", self.engine_option, str(exc)) from None
        needed: tuple[str, ...] = ENGINE_ATTRIBUTES
        if self.engine_option == "scaled-map":
            needed = ("rated_power_kw", "displacement_l")[: 2 if self.scaled_map_sizing == "displacement" else 1]
        for name in needed:
            if getattr(self, name) is None:
                raise CarSpecError(name, None, f"needed for the engine {self.engine_option!r} (no measured engine)")
            _in_range(name, getattr(self, name))

    def _check_road_load(self) -> None:
        rl = self.road_load
        for key in ("f0_n", "f2_n_per_kmh2"):
            v = getattr(rl, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise CarSpecError(f"road_load.{key}", v, "expected a finite number >= 0")
        if not math.isfinite(rl.f1_n_per_kmh):
            raise CarSpecError("road_load.f1_n_per_kmh", rl.f1_n_per_kmh, "expected a finite number")
        if rl.force(100.0 / 3.6) <= 0:
            raise CarSpecError("road_load", rl, "the road load at 100 km/h must be positive")

    def _check_consistency(self) -> None:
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


def _in_range(name: str, v) -> None:
    lo, hi = RANGES[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
        raise CarSpecError(name, v, f"expected a number in [{lo:g}, {hi:g}]")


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
    rated power times :data:`DRIVELINE_EFFICIENCY_FULL_LOAD` is below the cycle's peak demand.
    A car without a stated rated power (a measured engine) is checked with its engine's."""
    need = required_power_kw(spec, cycle)
    power_kw = spec.rated_power_kw
    if power_kw is None:
        from benchkit.sim.physics import RPM_TO_RADS

        e = car_engine(spec)
        power_kw = max(t * n * RPM_TO_RADS for n, t in zip(e.speeds_rpm, e.max_torque_nm)) / 1e3
    if power_kw * DRIVELINE_EFFICIENCY_FULL_LOAD < need:
        raise CarSpecError(
            "rated_power_kw",
            power_kw,
            f"cycle '{cycle.name}' needs {need:.1f} kW at the wheels, more than "
            f"{100 * DRIVELINE_EFFICIENCY_FULL_LOAD:.0f} % of the rated power",
        )


def car_engine(spec: CarSpec) -> Engine:
    """The car's engine: the measured one, else the engine choice ``spec.engine_option`` made
    from its attributes (:data:`benchkit.sim.engines.ENGINE_OPTIONS`)."""
    if spec.engine is not None:
        return spec.engine
    option = engine_option(spec.engine_option)
    assert spec.rated_power_kw is not None  # CarSpec.__post_init__ checks the engine's attributes
    if not option.is_engine_model:
        return scaled_map_engine(
            spec.rated_power_kw,
            spec.displacement_l,
            spec.scaled_map_sizing,
            fuel_cutoff_rpm=spec.fuel_cutoff_rpm,
            idle_speed_rpm=spec.idle_speed_rpm,
            accessory=list(spec.accessory),
        )
    assert spec.displacement_l is not None and spec.cylinders is not None
    return model_engine(
        spec.displacement_l,
        int(spec.cylinders),
        spec.rated_power_kw,
        rated_speed_rpm=spec.rated_speed_rpm,
        stroke_m=spec.stroke_m,
        coefficients=spec.engine_coefficients or option.model_coefficients(),
        accessory=list(spec.accessory),
        fuel_cutoff_rpm=spec.fuel_cutoff_rpm,
        idle_speed_rpm=spec.idle_speed_rpm,
    )


def build_car(spec: CarSpec, cvt_loss: CvtLoss, *, cycles=()) -> Driveline:
    """The driveline of ``spec`` with ``cvt_loss`` (the CVT map lookup) in its CVT.

    The one place a :class:`~benchkit.sim.model.Driveline` is made (presets, ``vehicle.json``,
    fleet, sweeps and diagnoses all come here).

    Parameters
    ----------
    spec : CarSpec
        The car.
    cvt_loss : callable
        CVT loss T_loss(ratio [-], input speed [r/min], input torque [N·m]) [N·m], the map lookup.
    cycles : sequence of Cycle
        Each is checked with :func:`check_power_for` first.

    Returns
    -------
    Driveline
        With the ratio schedule ``spec.schedule``, else benchkit's generated variogram.
    """
    from benchkit.sim.presets import default_torque_converter, variogram_for

    for cycle in cycles:
        check_power_for(spec, cycle)
    engine = car_engine(spec)
    # CarSpec.__post_init__ sets both ends (from n_v_rpm_per_mph) or raises
    assert spec.ratio_min is not None and spec.ratio_max is not None
    tc = spec.torque_converter if spec.torque_converter is not None else default_torque_converter(spec.stall_k)
    dl = Driveline(
        engine=engine,
        torque_converter=tc,
        road=spec.road_load,
        cvt_loss=cvt_loss,
        schedule=_PLACEHOLDER,
        ratio_min=float(spec.ratio_min),
        ratio_max=float(spec.ratio_max),
        notes={**spec.notes, "engine": "measured" if spec.engine is not None else spec.engine_option},
        **{k: getattr(spec, k) for k in _AS_STATED},
    )
    dl.schedule = spec.schedule if spec.schedule is not None else variogram_for(dl)
    return dl


__all__ = [
    "ENGINE_ATTRIBUTES",
    "LIMITS",
    "RANGES",
    "CarSpec",
    "CarSpecError",
    "build_car",
    "car_engine",
    "check_power_for",
    "overdrive_ratio",
    "required_power_kw",
    "road_load_from_epa",
]
