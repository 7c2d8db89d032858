"""The ``paper-car`` preset: the test car of the paper's Table 3, with stated assumptions.

Given by the paper: curb mass 1581 kg + 100 kg on board (driver and passenger), 249 kW,
5003 x 1830 x 1490 mm, CVT ratio range 0.378..2.631, TCC locked at 20 and unlocked at 15 km/h,
road load Eq. 47 as read in docs/paper-readings.md: F = 144.2 + 0.0371 u² [N], u in km/h.

Not given; benchkit's assumptions (each a named constant below):

* engine (default option ``willans-epa``): benchkit's physical engine model
  (``benchkit.sim.engine_model``) of a 3.5 L V6 rated 249 kW at 7000 r/min, with the friction and
  pumping coefficients fitted on the Saturn 1.9 L map (NREL ADVISOR, SAE 910676) and the
  indicated efficiency refitted fleet-wide on the bundled EPA file (``EPA_2022_COEFFICIENTS``,
  0.437 instead of the 1991 map's 0.369). Why this engine: the paper's ratio range 0.378..2.631
  (coverage 7.0) is that of the Jatco CVT8, whose high-torque variant (JF017E, 380 N·m) is built
  behind 3.5 L V6 engines; 249 kW from 3.5 L at 7000 r/min puts the peak BMEP at 13.5 bar, what
  naturally aspirated engines reach (a lower rated speed would need more). The size was chosen
  from these facts before any forecast was run, not from the drum results; the efficiency is
  calibration on the EPA cars, never on this car.
* engine, option ``willans`` (preset ``paper-car-willans``): the same engine model with the
  Saturn map's indicated efficiency (0.369).
* engine, option ``scaled-advisor`` (preset ``paper-car-scaled-advisor``): the Saturn 1.9 L map
  scaled to 249 kW by torque: T'(n) = s T(n), fuel'(n, T') = s fuel(n, T'/s), s = 249/95 = 2.62,
  speeds kept. Motoring torque from a friction-mean-effective-pressure model,
  FMEP = 0.97 + 0.15 N + 0.05 N² bar (N in 1000 r/min), on the scaled displacement 1.9 L x s.
  Closed-throttle fuel: the Willans line of the two lowest map torques extrapolated to 0 N·m (at
  least 30 % of the lowest row), held for T <= 0. It has the part-load friction and pumping of a
  ~5 L engine and burns 50..100 % more than the drum tests; kept to show that.
* accessory torque (Eq. 36): 4 N·m at 0 r/min rising linearly to 10 N·m at 6000 r/min.
* final drive (intermediate x final) 5.6, wheel rolling radius 0.33 m (a 225/55 R17 tyre).
* inertias: engine + TC pump 0.20, CVT input 0.05, CVT output 0.08, 1.0 per wheel [kg·m²].
* torque converter: benchkit's default characteristic, capacity scaled to stall K = 160.
* idle 750 r/min, fuel cut-off above 1100 r/min, fuel density 0.745 kg/L.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TypedDict

import numpy as np
import pandas as pd

from benchkit.sim.engine import Engine
from benchkit.sim.model import CvtLoss, Driveline
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule
from benchkit.sim.torque_converter import DEFAULT_TC, TorqueConverter

RATED_POWER_KW = 249.0
SOURCE_POWER_KW = 95.0
SOURCE_DISPLACEMENT_L = 1.9
ACCESSORY = [(0.0, 4.0), (6000.0, 10.0)]


class RoadLoadRecord(TypedDict):
    """EPA-style road-load coefficients: F = f0 + f1 u + f2 u² [N], u in km/h."""

    f0_n: float
    f1_n_per_kmh: float
    f2_n_per_kmh2: float


class InertiaRecord(TypedDict):
    """Rotating inertias [kg·m²]: engine + TC pump, CVT input, CVT output, one wheel."""

    engine: float
    cvt_input: float
    cvt_output: float
    wheel: float


class PaperCarRecord(TypedDict):
    """The paper car's attributes (:data:`PAPER_CAR`), as a vehicle file writes them."""

    name: str
    curb_mass_kg: float
    payload_kg: float
    wheel_radius_m: float
    final_drive_ratio: float
    ratio_min: float
    ratio_max: float
    road_load: RoadLoadRecord
    inertia_kgm2: InertiaRecord
    n_wheels: int
    tcc_lock_kmh: float
    tcc_unlock_kmh: float
    idle_speed_rpm: float
    fuel_density_kg_per_l: float


class EngineModelRecord(TypedDict):
    """The engine model's attributes of a car (:data:`PAPER_CAR_ENGINE_MODEL`)."""

    displacement_l: float
    cylinders: int
    rated_speed_rpm: float


PAPER_CAR: PaperCarRecord = {
    "name": "paper-car",
    "curb_mass_kg": 1581.0,
    "payload_kg": 100.0,
    "wheel_radius_m": 0.33,
    "final_drive_ratio": 5.6,
    "ratio_min": 0.378,
    "ratio_max": 2.631,
    "road_load": {"f0_n": 144.2, "f1_n_per_kmh": 0.0, "f2_n_per_kmh2": 0.0371},
    "inertia_kgm2": {"engine": 0.20, "cvt_input": 0.05, "cvt_output": 0.08, "wheel": 1.0},
    "n_wheels": 4,
    "tcc_lock_kmh": 20.0,
    "tcc_unlock_kmh": 15.0,
    "idle_speed_rpm": 750.0,
    "fuel_density_kg_per_l": 0.745,
}
STALL_K = 160.0


def fmep_motoring_torque_nm(speed_rpm, displacement_l: float):
    """Motoring torque [N·m] (negative) from FMEP = 0.97 + 0.15 N + 0.05 N² bar, N = n/1000."""
    x = np.asarray(speed_rpm, dtype=float) / 1000.0
    fmep_pa = (0.97 + 0.15 * x + 0.05 * x * x) * 1e5
    return -fmep_pa * displacement_l * 1e-3 / (4.0 * np.pi)


def scaled_engine(
    scale: float,
    *,
    fuel_cutoff_rpm: float = 1100.0,
    idle_speed_rpm: float = 750.0,
    displacement_l: float | None = None,
    part_load_scale: float | None = None,
) -> Engine:
    """The bundled Saturn 1.9 L map scaled by ``scale`` in torque (see module docstring).

    ``displacement_l`` sets the friction (motoring) curve; default: 1.9 L x ``scale``.
    ``part_load_scale`` (default ``scale``) scales the fuel map's torque axis and fuel separately
    from the full-load curve: a downsized turbo engine burns at part load like its displacement
    (``part_load_scale`` = displacement / 1.9 L) while its boost gives the full load of its
    rated power (``scale``). Above the scaled map's top torque the fuel follows the Willans line
    of its two highest torques, up to the full-load torque.
    """
    pkg = resources.files("benchkit.data") / "engines"
    with (pkg / "si95_saturn_1p9l_fuel_map.csv").open() as fh:
        fm = pd.read_csv(fh)
    with (pkg / "si95_saturn_1p9l_full_load.csv").open() as fh:
        fl = pd.read_csv(fh)
    s_pl = scale if part_load_scale is None else part_load_scale
    grid = fm.pivot_table(index="speed_rpm", columns="torque_nm", values="fuel_g_per_s")
    torques = grid.columns.to_numpy(float)
    z = grid.to_numpy(float)
    slope = (z[:, 1] - z[:, 0]) / (torques[1] - torques[0])
    z0 = np.maximum(z[:, 0] - slope * torques[0], 0.3 * z[:, 0])  # Willans line to 0 N·m
    speeds = grid.index.to_numpy(float)
    displacement = SOURCE_DISPLACEMENT_L * scale if displacement_l is None else displacement_l
    t_motor = fmep_motoring_torque_nm(fl["speed_rpm"], displacement)
    t_min = float(np.min(t_motor)) * 1.05
    t_axis = [t_min, 0.0, *(torques * s_pl)]
    cols = [z0 * s_pl, z0 * s_pl, *(z * s_pl).T]  # fuel' = s fuel(n, T'/s)
    t_full = float(fl["max_torque_nm"].max() * scale)
    if t_full > t_axis[-1] * 1.001:  # boosted region beyond the scaled map: Willans line
        top_slope = (cols[-1] - cols[-2]) / (t_axis[-1] - t_axis[-2])
        cols.append(cols[-1] + top_slope * (t_full - t_axis[-1]))
        t_axis.append(t_full)
    return Engine(
        speeds_rpm=fl["speed_rpm"].astype(float).tolist(),
        max_torque_nm=(fl["max_torque_nm"] * scale).tolist(),
        motoring_torque_nm=t_motor.tolist(),
        fuel_speeds_rpm=speeds.tolist(),
        fuel_torques_nm=[float(t) for t in t_axis],
        fuel_g_per_s=np.column_stack(cols).tolist(),
        accessory=ACCESSORY,
        fuel_cutoff_rpm=fuel_cutoff_rpm,
        idle_speed_rpm=idle_speed_rpm,
    )


def default_torque_converter(stall_k: float = STALL_K) -> TorqueConverter:
    f = stall_k / DEFAULT_TC["capacity_factor_rpm_per_sqrt_nm"][0]
    return TorqueConverter.from_table(
        DEFAULT_TC["speed_ratio"],
        DEFAULT_TC["torque_ratio"],
        [k * f for k in DEFAULT_TC["capacity_factor_rpm_per_sqrt_nm"]],
    )


#: the ``paper-car`` engine options (``paper_car(..., engine=...)``): name -> builder of the Engine
PAPER_CAR_ENGINES = ("willans-epa", "willans", "scaled-advisor")
#: the engine model's attributes for the paper car (not given by the paper; see the module docstring)
PAPER_CAR_ENGINE_MODEL: EngineModelRecord = {"displacement_l": 3.5, "cylinders": 6, "rated_speed_rpm": 7000.0}


def _paper_engine(engine: str) -> Engine | None:
    builders = {
        "scaled-advisor": lambda: scaled_engine(RATED_POWER_KW / SOURCE_POWER_KW),
        "willans": lambda: None,
        "willans-epa": lambda: None,
    }
    if engine not in builders:
        raise ValueError(f"unknown paper-car engine {engine!r}; available: {', '.join(PAPER_CAR_ENGINES)}")
    return builders[engine]()


def paper_car_spec(engine: str = "willans-epa"):
    """The paper's test car as a :class:`benchkit.sim.car.CarSpec` (module docstring).

    ``engine``: ``willans-epa`` (the default: the physical engine model,
    :mod:`benchkit.sim.engine_model`, of a 3.5 L V6 rated at 7000 r/min, with the indicated
    efficiency refitted on the bundled EPA fleet, ``EPA_2022_COEFFICIENTS``: calibrated on the
    EPA cars, not on this car's drum results), ``willans`` (the same with the coefficients fitted
    on the Saturn map) or ``scaled-advisor`` (the Saturn map scaled to 249 kW).
    """
    from benchkit.sim.car import CarSpec

    p = PAPER_CAR
    rl = p["road_load"]
    j = p["inertia_kgm2"]
    from benchkit.sim.engine_model import EPA_2022_COEFFICIENTS

    notes: dict[str, str | float] = {"preset": "paper-car", "engine_option": engine}
    if engine == "scaled-advisor":
        notes["engine_scale"] = RATED_POWER_KW / SOURCE_POWER_KW
    return CarSpec(
        name=p["name"],
        mass_kg=p["curb_mass_kg"] + p["payload_kg"],
        road_load=RoadLoad(rl["f0_n"], rl["f1_n_per_kmh"], rl["f2_n_per_kmh2"]),
        rated_power_kw=RATED_POWER_KW,
        final_drive_ratio=p["final_drive_ratio"],
        wheel_radius_m=p["wheel_radius_m"],
        ratio_min=p["ratio_min"],
        ratio_max=p["ratio_max"],
        engine=_paper_engine(engine),
        accessory=tuple(ACCESSORY),
        idle_speed_rpm=p["idle_speed_rpm"],
        fuel_cutoff_rpm=1100.0,
        fuel_density_kg_per_l=p["fuel_density_kg_per_l"],
        j_engine_kgm2=j["engine"],
        j_cvt_input_kgm2=j["cvt_input"],
        j_cvt_output_kgm2=j["cvt_output"],
        j_wheel_kgm2=j["wheel"],
        n_wheels=p["n_wheels"],
        tcc_lock_kmh=p["tcc_lock_kmh"],
        tcc_unlock_kmh=p["tcc_unlock_kmh"],
        stall_k=STALL_K,
        notes=notes,
        engine_coefficients=EPA_2022_COEFFICIENTS if engine == "willans-epa" else None,
        **PAPER_CAR_ENGINE_MODEL,
    )


def paper_car(cvt_loss: CvtLoss, schedule: SpeedSchedule | None = None, engine: str = "willans-epa") -> Driveline:
    """The paper's test car driving a CVT whose loss is ``cvt_loss`` (the map lookup).

    Without ``schedule`` benchkit generates its optimal economic variogram for this car.
    ``engine`` picks the engine (:data:`PAPER_CAR_ENGINES`, see :func:`paper_car_spec`).
    Built by :func:`benchkit.sim.car.build_car`.
    """
    from dataclasses import replace

    from benchkit.sim.car import build_car

    spec = paper_car_spec(engine)
    return build_car(replace(spec, schedule=schedule) if schedule is not None else spec, cvt_loss)


def variogram_for(dl: Driveline) -> SpeedSchedule:
    from benchkit.sim.variogram import generate_variogram

    return generate_variogram(
        dl.engine,
        dl.cvt_loss,
        wheel_radius_m=dl.wheel_radius_m,
        final_drive_ratio=dl.final_drive_ratio,
        ratio_min=dl.ratio_min,
        ratio_max=dl.ratio_max,
        force_available=dl.force_available_n,
    )


def write_paper_car(folder: str | Path, engine: str = "willans-epa") -> Path:
    """Write the preset as a contract ``vehicle.json`` with its engine CSVs into ``folder``.

    A template for other cars, and the same car ``--vehicle`` reads: ``benchkit forecast
    --vehicle <folder>/vehicle.json`` forecasts what ``--preset paper-car`` does. ``engine``
    (:data:`PAPER_CAR_ENGINES`): with ``willans`` or ``willans-epa`` the engine model's maps are
    written, so that any command reading a ``vehicle.json`` uses the engine model.
    """
    from benchkit.io.atomic import atomic_write_json, atomic_write_text
    from benchkit.sim.car import car_engine

    folder = Path(folder)
    eng = car_engine(paper_car_spec(engine))
    rows = [
        f"{n:g},{t:.6g},{z:.6g}"
        for n, zrow in zip(eng.fuel_speeds_rpm, eng.fuel_g_per_s)
        for t, z in zip(eng.fuel_torques_nm, zrow)
    ]
    atomic_write_text(folder / "engine_fuel_map.csv", "speed_rpm,torque_nm,fuel_g_per_s\n" + "\n".join(rows) + "\n")
    rows = [
        f"{n:g},{tmax:.6g},{tm:.6g}" for n, tmax, tm in zip(eng.speeds_rpm, eng.max_torque_nm, eng.motoring_torque_nm)
    ]
    atomic_write_text(
        folder / "engine_full_load.csv", "speed_rpm,max_torque_nm,motoring_torque_nm\n" + "\n".join(rows) + "\n"
    )
    tc = default_torque_converter()
    k = [(1.0 / c**0.5) if c > 0 else 1e9 for c in tc.pump_coeff]
    doc = {
        **PAPER_CAR,
        "engine": {
            "fuel_map": "engine_fuel_map.csv",
            "full_load": "engine_full_load.csv",
            "accessory_torque_nm": [list(a) for a in eng.accessory],
            "fuel_cutoff_rpm": eng.fuel_cutoff_rpm,
        },
        "torque_converter": {
            "speed_ratio": tc.speed_ratio,
            "torque_ratio": tc.torque_ratio,
            "capacity_factor_rpm_per_sqrt_nm": k,
        },
        "notes": f"benchkit paper-car preset, engine {engine}" + "; assumptions in benchkit/sim/presets.py",
    }
    return atomic_write_json(folder / "vehicle.json", doc)
