"""What a sweep may vary: the registry of swept parameters.

``batch`` parameters vary inside one vectorised simulation (``benchkit.sim.batch``); ``group``
parameters change the driveline itself (another engine, another schedule table), so variants
that differ in them run in separate batches. Each parameter checks its own values; a value
that fails the check fails its variant (recorded with the reason), not the sweep.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from benchkit.sim.car import RANGES as CAR_RANGES

MAP_BOUNDS = {"lower": -1.0, "mean": 0.0, "upper": 1.0}


@dataclass(frozen=True)
class Parameter:
    """One sweepable parameter: its unit, whether it batches, and its value check."""

    name: str
    unit: str
    kind: str  # "batch" or "group"
    numeric: bool
    check: Callable[[object], str | None]
    doc: str


def _positive(x) -> str | None:
    return None if x > 0 else f"must be > 0, got {x:g}"


def _non_negative(x) -> str | None:
    return None if x >= 0 else f"must be >= 0, got {x:g}"


def _car_range(name: str) -> Callable[[object], str | None]:
    """The car builder's physical range of ``name`` (``benchkit.sim.car.RANGES``): a mass of
    1e300 kg is a failed design with its reason, not a row of 5e300 L/100 km."""
    lo, hi = CAR_RANGES[name]

    def check(x) -> str | None:
        return None if lo <= x <= hi else f"must be in [{lo:g}, {hi:g}] (a car's physical range), got {x:g}"

    return check


def _blend(x) -> str | None:
    return None if -1.0 <= x <= 1.0 else f"must be in [-1, 1], got {x:g}"


def _bound(x) -> str | None:
    return None if x in MAP_BOUNDS else f"must be one of {', '.join(MAP_BOUNDS)}, got {x!r}"


def _schedule(x) -> str | None:
    ok = x == "optimal" or str(x).lower().endswith(".csv")
    return None if ok else f"must be 'optimal' or a schedule CSV path, got {x!r}"


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("mass_kg", "kg", "batch", True, _car_range("mass_kg"), "test mass"),
        Parameter(
            "final_drive_ratio", "-", "batch", True, _car_range("final_drive_ratio"), "intermediate x final drive ratio"
        ),
        Parameter(
            "ratio_min", "-", "batch", True, _car_range("ratio_min"), "smallest CVT ratio (overdrive end, Eq. 16)"
        ),
        Parameter("ratio_max", "-", "batch", True, _car_range("ratio_max"), "largest CVT ratio (launch end, Eq. 16)"),
        Parameter("map_bound", "-", "batch", False, _bound, "CVT loss map: lower, mean or upper bound (Eq. 42)"),
        Parameter("loss_blend", "-", "batch", True, _blend, "between the bound maps: -1 lower, 0 mean, +1 upper"),
        Parameter("schedule_speed_scale", "-", "batch", True, _positive, "factor on the schedule's target input speed"),
        Parameter("road_load_scale", "-", "batch", True, _non_negative, "factor on the road-load coefficients"),
        Parameter(
            "engine_scale",
            "-",
            "group",
            True,
            _positive,
            "engine scaled in torque (and fuel) by this factor, speeds kept; the optimal schedule is regenerated",
        ),
        Parameter("schedule", "-", "group", False, _schedule, "'optimal' (benchkit's variogram) or a schedule CSV"),
    )
}


def check_variant(params: dict, ratio_min: float, ratio_max: float) -> str:
    """Why the variant ``params`` cannot be simulated ('' if it can): the checks of its swept
    values, and its ratio range (``ratio_min`` < ``ratio_max``, swept or the base car's)."""
    for name, value in params.items():
        problem = PARAMETERS[name].check(value)
        if problem:
            return f"{name} {problem}"
    lo, hi = ratio_min, ratio_max
    if lo >= hi:
        return f"ratio_min {lo:g} must be below ratio_max {hi:g}"
    return ""
