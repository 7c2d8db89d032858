"""Build a :class:`Driveline` from a validated ``vehicle.json`` (data contract section 3)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from benchkit.io.errors import InputError
from benchkit.io.tables import read_throttle_map
from benchkit.io.vehicle import VehicleSpec
from benchkit.sim.engine import engine_from_files
from benchkit.sim.model import CvtLoss, Driveline, Standstill
from benchkit.sim.presets import default_torque_converter, variogram_for
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule, read_schedule_csv
from benchkit.sim.torque_converter import TorqueConverter

_PLACEHOLDER = SpeedSchedule([0.0, 1.0], [0.0, 100.0], [[1500.0, 1500.0], [1500.0, 1500.0]], "placeholder")


def driveline_from_vehicle(
    spec: VehicleSpec, base_dir: str | Path, cvt_loss: CvtLoss, schedule: SpeedSchedule | None = None
) -> Driveline:
    """The vehicle's driveline with ``cvt_loss`` (the map lookup) in its CVT.

    The ratio schedule is, first that applies: ``schedule``; the vehicle's ``cvt_schedule`` CSV;
    benchkit's generated optimal economic variogram. The torque converter is the vehicle's, or
    benchkit's documented default (``benchkit.sim.torque_converter.DEFAULT_TC``).
    """
    base = Path(base_dir)
    e = spec.engine
    engine = engine_from_files(
        base / e.fuel_map, base / e.full_load, e.accessory_torque_nm, e.fuel_cutoff_rpm, spec.idle_speed_rpm
    )
    if e.throttle_map is not None:  # the measured T_e(alpha, n) replaces the default linear map (Eq. 1)
        engine = replace(engine, throttle_map=read_throttle_map(base / e.throttle_map))
    tc = (
        TorqueConverter.from_table(
            spec.torque_converter.speed_ratio,
            spec.torque_converter.torque_ratio,
            spec.torque_converter.capacity_factor_rpm_per_sqrt_nm,
        )
        if spec.torque_converter is not None
        else default_torque_converter()
    )
    rl, j = spec.road_load, spec.inertia_kgm2
    dl = Driveline(
        name=spec.name,
        engine=engine,
        torque_converter=tc,
        road=RoadLoad(rl.f0_n, rl.f1_n_per_kmh, rl.f2_n_per_kmh2),
        cvt_loss=cvt_loss,
        schedule=_PLACEHOLDER,
        mass_kg=spec.test_mass_kg,
        wheel_radius_m=spec.wheel_radius_m,
        final_drive_ratio=spec.final_drive_ratio,
        ratio_min=spec.ratio_min,
        ratio_max=spec.ratio_max,
        j_engine_kgm2=j.engine,
        j_cvt_input_kgm2=j.cvt_input,
        j_cvt_output_kgm2=j.cvt_output,
        j_wheel_kgm2=j.wheel,
        n_wheels=spec.n_wheels,
        tcc_lock_kmh=spec.tcc_lock_kmh,
        tcc_unlock_kmh=spec.tcc_unlock_kmh,
        fuel_density_kg_per_l=spec.fuel_density_kg_per_l,
        standstill=Standstill(spec.standstill.mode, spec.standstill.drag_torque_nm),
        notes={"vehicle": spec.name},
    )
    if schedule is None and spec.cvt_schedule is not None:
        schedule = read_schedule_csv(base / spec.cvt_schedule)
    dl.schedule = schedule if schedule is not None else variogram_for(dl)
    return dl


#: the vehicle presets benchkit bundles: name -> the ``paper_car`` engine option
PRESETS = {"paper-car": "willans-epa", "paper-car-willans": "willans", "paper-car-scaled-advisor": "scaled-advisor"}


def build_driveline(
    preset: str | None, vehicle: str | Path | None, cvt_loss: CvtLoss, schedule_csv: str | Path | None = None
) -> Driveline:
    """The driveline of a ``vehicle.json`` or of a preset (default ``paper-car``), with ``cvt_loss``.

    ``schedule_csv`` (a ratio-schedule CSV) replaces the vehicle's schedule.
    """
    schedule = read_schedule_csv(schedule_csv) if schedule_csv else None
    if vehicle is not None:
        from benchkit.io.vehicle import read_vehicle

        spec, base = read_vehicle(vehicle)
        return driveline_from_vehicle(spec, base, cvt_loss, schedule)
    if preset not in (None, *PRESETS):
        raise InputError(str(preset), f"unknown preset; available: {', '.join(PRESETS)}")
    from benchkit.sim.presets import paper_car

    return paper_car(cvt_loss, schedule, engine=PRESETS[preset or "paper-car"])
