"""``vehicle.json`` (data contract section 3), validated with pydantic.

Extra keys are allowed and kept (``VehicleSpec.model_extra``); :func:`write_vehicle` writes them
back unchanged. File references (fuel map, full load, schedules) are resolved relative to the
``vehicle.json`` they come from. The engine is measured maps, or (since benchkit 0.2.0, contract
section 3.1) ``engine.model`` with the attributes benchkit makes it from: every earlier
``vehicle.json`` reads as before.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, model_validator

from benchkit.io.containment import resolve_inside
from benchkit.io.engine_names import RENAMED_ENGINES  # former engine.model names, refused naming the new one
from benchkit.io.errors import InputError, read_json_object, validated
from benchkit.io.plausible import VEHICLE_RANGES, check_json_numbers


class RoadLoadSpec(BaseModel):
    """F = f0 + f1 u + f2 u² [N], u in km/h (Eq. 47 convention)."""

    model_config = ConfigDict(extra="allow")
    f0_n: float = Field(ge=0)
    f1_n_per_kmh: float = 0.0
    f2_n_per_kmh2: float = Field(ge=0)


class InertiaSpec(BaseModel):
    """``inertia_kgm2``: the rotating inertias [kg·m²]."""

    model_config = ConfigDict(extra="allow")
    engine: float = Field(ge=0, description="J_B: flywheel, TC pump, TCC primary [kg·m²]")
    cvt_input: float = Field(ge=0, description="J_p: primary pulley, planetary set, turbine [kg·m²]")
    cvt_output: float = Field(ge=0, description="J_s: secondary pulley, gears, final drive [kg·m²]")
    wheel: float = Field(ge=0, description="J_wh per wheel [kg·m²]")


class TorqueConverterSpec(BaseModel):
    """``torque_converter``: speed ratio, torque ratio and capacity factor [r/min/sqrt(N·m)] (SAE J643), same lengths, speed ratio increasing."""

    model_config = ConfigDict(extra="allow")
    speed_ratio: list[float] = Field(min_length=2)
    torque_ratio: list[float] = Field(min_length=2)
    capacity_factor_rpm_per_sqrt_nm: list[float] = Field(min_length=2)

    @model_validator(mode="after")
    def _same_length(self):
        n = len(self.speed_ratio)
        if len(self.torque_ratio) != n or len(self.capacity_factor_rpm_per_sqrt_nm) != n:
            raise ValueError("speed_ratio, torque_ratio and capacity_factor_rpm_per_sqrt_nm need the same length")
        if any(b <= a for a, b in zip(self.speed_ratio, self.speed_ratio[1:])):
            raise ValueError("speed_ratio must increase")
        return self


class StandstillSpec(BaseModel):
    """What the TCU does at standstill with the brake held: ``drive`` (the converter stalls against
    the held car, the default) or ``neutral`` (neutral-idle control: the forward clutch opens and
    the engine idles against ``drag_torque_nm`` at the converter pump) [N·m]."""

    model_config = ConfigDict(extra="allow")
    mode: Literal["drive", "neutral"] = "drive"
    drag_torque_nm: float = Field(0.0, ge=0, lt=1000)

    @model_validator(mode="after")
    def _drag_for_neutral(self):
        if self.mode == "neutral" and "drag_torque_nm" not in self.model_fields_set:
            raise ValueError("standstill mode 'neutral' needs drag_torque_nm (the drag at the pump, N·m)")
        return self


#: the engines a ``vehicle.json`` may state by attribute (``engine.model``), the keys of
#: ``benchkit.sim.engines.ENGINE_OPTIONS`` (a test holds the two equal)
ENGINE_MODELS = ("engine-model", "engine-model-saturn", "scaled-map")


class EngineSpec(BaseModel):
    """The engine: measured maps (``fuel_map`` and ``full_load``), or ``model`` with the attributes
    it is made from (data contract section 3.1)."""

    model_config = ConfigDict(extra="allow")
    fuel_map: Optional[str] = None
    full_load: Optional[str] = None
    accessory_torque_nm: list[tuple[float, float]] = Field(default_factory=lambda: [(0.0, 0.0)])
    fuel_cutoff_rpm: float = 1100.0
    throttle_map: Optional[str] = None
    model: Optional[str] = Field(None, description="engine made from the attributes below: ENGINE_MODELS")
    rated_power_kw: Optional[PositiveFloat] = Field(None, description="rated power [kW]")
    rated_speed_rpm: Optional[PositiveFloat] = Field(None, description="speed of the rated power [r/min]")
    displacement_l: Optional[PositiveFloat] = Field(None, description="displacement [L]")
    cylinders: Optional[int] = Field(None, ge=1, le=24)
    stroke_m: Optional[PositiveFloat] = Field(None, description="stroke [m]; a square engine when absent")
    scaled_map_sizing: Literal["displacement", "power"] = "displacement"

    @model_validator(mode="after")
    def _measured_or_model(self):
        if self.model is None:
            if self.fuel_map is None or self.full_load is None:
                raise ValueError(
                    "engine needs fuel_map and full_load (measured maps), or model with the attributes it is "
                    f"made from (one of {', '.join(ENGINE_MODELS)})"
                )
            return self
        if self.model in RENAMED_ENGINES:
            new = RENAMED_ENGINES[self.model]
            raise ValueError(f"engine.model {self.model!r} was renamed {new!r} (benchkit 0.2.0); use {new!r}")
        if self.model not in ENGINE_MODELS:
            raise ValueError(f"engine.model {self.model!r} is not one of {', '.join(ENGINE_MODELS)}")
        if self.fuel_map is not None or self.full_load is not None or self.throttle_map is not None:
            raise ValueError("engine gives maps (fuel_map, full_load, throttle_map) or a model, not both")
        needed = ["rated_power_kw"]
        if self.model != "scaled-map":
            needed += ["displacement_l", "cylinders"]
        elif self.scaled_map_sizing == "displacement":
            needed += ["displacement_l"]
        missing = [k for k in needed if getattr(self, k) is None]
        if missing:
            raise ValueError(f"engine.model {self.model!r} needs {', '.join(missing)}")
        return self

    @property
    def files(self) -> list[tuple[str, str]]:
        """(key, file name) of the engine's files, relative to ``vehicle.json``."""
        keys = ("fuel_map", "full_load", "throttle_map")
        return [(f"engine.{k}", getattr(self, k)) for k in keys if getattr(self, k) is not None]


class VehicleSpec(BaseModel):
    """The keys of ``vehicle.json``; ``base_dir`` is where relative file names resolve."""

    model_config = ConfigDict(extra="allow")
    name: str = "vehicle"
    curb_mass_kg: PositiveFloat
    payload_kg: float = Field(0.0, ge=0)
    wheel_radius_m: PositiveFloat
    final_drive_ratio: PositiveFloat
    ratio_min: PositiveFloat
    ratio_max: PositiveFloat
    road_load: RoadLoadSpec
    inertia_kgm2: InertiaSpec
    n_wheels: int = Field(4, ge=2)
    tcc_lock_kmh: float = 20.0
    tcc_unlock_kmh: float = 15.0
    idle_speed_rpm: PositiveFloat = 750.0
    fuel_density_kg_per_l: PositiveFloat = 0.745
    engine: EngineSpec
    cvt_schedule: Optional[str] = None
    torque_converter: Optional[TorqueConverterSpec] = None
    standstill: StandstillSpec = Field(default_factory=lambda: StandstillSpec(mode="drive", drag_torque_nm=0.0))

    @model_validator(mode="after")
    def _ranges(self):
        if self.ratio_min >= self.ratio_max:
            raise ValueError(f"ratio_min {self.ratio_min} must be below ratio_max {self.ratio_max}")
        if self.tcc_unlock_kmh > self.tcc_lock_kmh:
            raise ValueError("tcc_unlock_kmh must not exceed tcc_lock_kmh")
        return self

    @property
    def test_mass_kg(self) -> float:
        return self.curb_mass_kg + self.payload_kg


def parse_vehicle(raw: dict, source: str | Path = "vehicle.json") -> VehicleSpec:
    """Validate a vehicle dict; errors name ``source`` and the key (numbers finite and in
    :data:`benchkit.io.plausible.VEHICLE_RANGES`)."""
    check_json_numbers(raw, source, VEHICLE_RANGES)
    return validated(VehicleSpec, raw, source)


def read_vehicle(path: str | Path) -> tuple[VehicleSpec, Path]:
    """Read ``vehicle.json``; return the spec and the folder its file names are relative to."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "vehicle file not found")
    raw = read_json_object(path)
    spec = parse_vehicle(raw, path)
    for key, ref in [*spec.engine.files, ("cvt_schedule", spec.cvt_schedule)]:
        if ref is None:
            continue
        try:
            target = resolve_inside(path.parent, ref, f"vehicle.json key '{key}'")
        except InputError as exc:
            raise InputError(path, exc.problem) from None
        if not target.is_file():
            raise InputError(path, f"key '{key}': file '{ref}' not found next to vehicle.json")
    return spec, path.parent


def write_vehicle(spec: VehicleSpec, path: str | Path) -> Path:
    """Write ``spec`` as ``vehicle.json`` atomically, extra keys included."""
    from benchkit.io.atomic import atomic_write_json

    return atomic_write_json(path, spec.model_dump(mode="json", exclude_none=True))
