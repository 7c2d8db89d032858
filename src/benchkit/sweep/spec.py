"""The sweep spec: a small TOML (or YAML) file, validated with pydantic.

Example (``examples/sweep-final-drive.toml``)::

    name = "final-drive"

    [base]
    preset = "paper-car"          # or: vehicle = "cars/my-car/vehicle.json"
    processed = "processed"       # where the map artefact is
    campaign = "paper-sample"     # optional; map_version = "latest", method = "piecewise"

    [run]
    cycles = ["nedc"]
    mode = "driver"

    [design]
    kind = "grid"                 # the cross product; or "lhs" with samples = N, seed = S

    [parameters]
    final_drive_ratio = [4.6, 5.1, 5.6, 6.1]
    mass_kg = { min = 1500, max = 1900, num = 5 }
    map_bound = ["lower", "mean", "upper"]

Relative paths (``base.processed``, ``base.vehicle``, ``base.schedule``, ``.csv`` values of the
``schedule`` parameter, ``.csv`` cycles) resolve against the spec file's folder, not the working
folder, so that a spec and its files move together (``docs/sweep.md``).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Literal, Optional, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from benchkit.io.errors import InputError, validated
from benchkit.sim.loop import MAX_DT_S
from benchkit.sweep.parameters import PARAMETERS


class Range(BaseModel):
    """A numeric range: ``num`` evenly spaced values for a grid; the interval for a sampled design."""

    model_config = ConfigDict(extra="forbid")
    min: float
    max: float
    num: Optional[int] = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _ordered(self):
        for key in ("min", "max"):
            if not math.isfinite(getattr(self, key)):
                raise ValueError(f"{key} {getattr(self, key)} is not a finite number")
        if self.max < self.min:
            raise ValueError(f"max {self.max:g} is below min {self.min:g}")
        return self


Values = Union[list[Union[float, str]], Range]

#: the most variants a sweep may have; a larger design is refused before anything is allocated
MAX_VARIANTS = 1_000_000


class BaseSection(BaseModel):
    """``[base]``: the car (``preset`` or ``vehicle``, optional ratio ``schedule``) and its map (``processed``,
    ``campaign``, ``map_version``, ``method``)."""

    model_config = ConfigDict(extra="forbid")
    preset: Optional[str] = None
    vehicle: Optional[str] = None
    schedule: Optional[str] = None
    processed: str = "processed"
    campaign: Optional[str] = None
    map_version: str = "latest"
    method: str = "piecewise"

    @model_validator(mode="after")
    def _one_car(self):
        if self.preset and self.vehicle:
            raise ValueError("give preset or vehicle, not both")
        if not self.vehicle and not self.preset:
            self.preset = "paper-car"
        return self


class RunSection(BaseModel):
    """``[run]``: the cycles, the driver mode, the time step ``dt_s`` [s] and the variants per task."""

    model_config = ConfigDict(extra="forbid")
    cycles: list[str] = Field(default_factory=lambda: ["nedc"], min_length=1)
    mode: str = "driver"
    dt_s: float = Field(default=0.1, gt=0, le=MAX_DT_S)
    chunk_size: Optional[int] = Field(default=None, ge=1, description="variants per task; default: automatic")

    @field_validator("cycles")
    @classmethod
    def _known_cycles(cls, v: list[str]) -> list[str]:
        from benchkit.sim.cycles import get_cycle

        for name in v:
            if not name.strip().lower().endswith(".csv"):
                get_cycle(name)  # ValueError listing the bundled cycles
        return v

    @field_validator("mode")
    @classmethod
    def _known_mode(cls, v: str) -> str:
        from benchkit.sim.driver import get_driver

        get_driver(v)  # ValueError naming the modes
        return v


class DesignSection(BaseModel):
    """``[design]``: ``grid`` (the cross product of the parameters) or ``lhs`` (a Latin hypercube of ``samples``
    variants with ``seed``)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["grid", "lhs"] = "grid"
    samples: Optional[int] = Field(default=None, ge=1)
    seed: int = 0

    @model_validator(mode="after")
    def _samples(self):
        if self.kind == "lhs" and self.samples is None:
            raise ValueError("design kind 'lhs' needs samples")
        return self


class SweepSpec(BaseModel):
    """A validated sweep spec; ``source`` is the file it came from (paths resolve against it)."""

    model_config = ConfigDict(extra="forbid")
    name: str
    base: BaseSection = Field(default_factory=BaseSection)
    run: RunSection = Field(default_factory=RunSection)
    design: DesignSection = Field(default_factory=DesignSection)
    parameters: dict[str, Values] = Field(min_length=1)
    source: str = Field(default="", exclude=True)

    @field_validator("name")
    @classmethod
    def _slug(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", v):
            raise ValueError("name must be letters, digits, '.', '_' or '-' (it names the output folder)")
        return v

    @model_validator(mode="after")
    def _known(self):
        for name, vals in self.parameters.items():
            if name not in PARAMETERS:
                raise ValueError(f"unknown parameter {name!r}; sweepable: {', '.join(PARAMETERS)}")
            p = PARAMETERS[name]
            if isinstance(vals, Range):
                if not p.numeric:
                    raise ValueError(f"{name} takes a list of values, not a range")
                if self.design.kind == "grid" and vals.num is None:
                    raise ValueError(f"{name}: a range in a grid design needs num")
            else:
                if not vals:
                    raise ValueError(f"{name}: the list of values is empty")
                if p.numeric and any(isinstance(v, str) for v in vals):
                    raise ValueError(f"{name} takes numbers")
                if p.numeric and any(not math.isfinite(float(v)) for v in vals):
                    bad = next(v for v in vals if not math.isfinite(float(v)))
                    raise ValueError(f"{name}: {bad} is not a finite number")
                if not p.numeric and any(not isinstance(v, str) for v in vals):
                    raise ValueError(f"{name} takes names (strings)")
        if "map_bound" in self.parameters and "loss_blend" in self.parameters:
            raise ValueError("sweep map_bound or loss_blend, not both (both set the CVT loss map)")
        n = self.n_variants
        if n > MAX_VARIANTS:
            how = (
                " x ".join(f"{k} {self._count(v)}" for k, v in self.parameters.items())
                if self.design.kind == "grid"
                else f"lhs samples {self.design.samples}"
            )
            raise ValueError(
                f"the design has {n:,} variants ({how}), more than the {MAX_VARIANTS:,} a sweep may have: "
                "use fewer values, or design kind 'lhs' with fewer samples"
            )
        return self

    @staticmethod
    def _count(vals) -> int:
        return int(vals.num or 1) if isinstance(vals, Range) else len(vals)

    @property
    def n_variants(self) -> int:
        """Variants the design makes (counted, not built)."""
        if self.design.kind == "lhs":
            return int(self.design.samples or 0)
        n = 1
        for v in self.parameters.values():
            n *= self._count(v)
        return n

    @property
    def folder(self) -> Path:
        """The folder relative paths resolve against."""
        return Path(self.source).parent if self.source else Path(".")

    def resolve(self, path: str) -> Path:
        """``path`` against the spec file's folder, normalised so that it reads (and works) from
        the working folder as printed: ``specs/../processed`` -> ``processed``."""
        p = Path(path)
        return p if p.is_absolute() else Path(os.path.normpath(self.folder / p))


def read_spec(path: str | Path) -> SweepSpec:
    """Read and validate a ``.toml`` (or ``.yaml`` / ``.yml``) sweep spec, or a clear :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such sweep spec file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(path, "not a UTF-8 text file") from None
    suffix = path.suffix.lower()
    if suffix == ".toml":
        import tomllib

        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(path, f"not valid TOML: {exc}") from None
    elif suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise InputError(
                path, "YAML specs need PyYAML: pip install 'benchkit[yaml]' (or write the spec as TOML)"
            ) from None
        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InputError(path, f"not valid YAML: {exc}") from None
    else:
        raise InputError(path, "a sweep spec is a .toml, .yaml or .yml file")
    if not isinstance(raw, dict):
        raise InputError(path, "expected a table of keys at the top level")
    spec = validated(SweepSpec, raw, path)
    spec.source = str(path)
    return spec
