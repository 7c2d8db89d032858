"""Physical ranges of the numeric fields users hand benchkit, and the check that applies them.

Every number in ``campaign.json`` and ``vehicle.json`` must be finite (JSON readers accept
``NaN`` and ``Infinity``; benchkit does not), and the keys below must lie in their range. A
value outside is refused with its key named; the ranges are wide on purpose: they catch a
typo, a unit slip or a placeholder (``1e308``), not an unusual rig or car.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from benchkit.io.errors import InputError

#: (low, high) inclusive, unit in words; keys as dotted paths, ``*`` matches any one key
CAMPAIGN_RANGES: dict[str, tuple[float, float, str]] = {
    "final_drive_ratio": (1.0, 20.0, ""),
    "sample_rate_hz": (1.0, 100_000.0, "Hz"),
    "oil_temp_setpoint_c": (-40.0, 200.0, "°C"),
    "oil_temp_tolerance_c": (0.01, 50.0, "°C"),
    "run_duration_s": (0.5, 86_400.0, "s"),
    "sensors.*.full_scale": (0.1, 100_000.0, "N·m"),
    "sensors.*.accuracy_class_pct": (0.0, 10.0, "%"),
    "output_equipment_loss.curves.*.a": (1e-6, 1000.0, "N·m"),
    "output_equipment_loss.curves.*.b": (-0.01, 0.01, "per r/min"),
    "torque_range_nm.*": (0.1, 100_000.0, "N·m"),
    "equipment_loss_range_nm.*": (0.001, 10_000.0, "N·m"),
    "min_incremental_efficiency": (0.05, 1.0, ""),
}

VEHICLE_RANGES: dict[str, tuple[float, float, str]] = {
    "curb_mass_kg": (100.0, 50_000.0, "kg"),
    "payload_kg": (0.0, 50_000.0, "kg"),
    "wheel_radius_m": (0.1, 2.0, "m"),
    "final_drive_ratio": (1.0, 20.0, ""),
    "ratio_min": (0.05, 20.0, ""),
    "ratio_max": (0.05, 20.0, ""),
    "road_load.f0_n": (1.0, 20_000.0, "N"),
    "road_load.f1_n_per_kmh": (-100.0, 100.0, "N/(km/h)"),
    "road_load.f2_n_per_kmh2": (1e-4, 2.0, "N/(km/h)²"),
    "inertia_kgm2.*": (0.0, 1000.0, "kg·m²"),
    "n_wheels": (2.0, 20.0, ""),
    "tcc_lock_kmh": (0.0, 300.0, "km/h"),
    "tcc_unlock_kmh": (0.0, 300.0, "km/h"),
    "idle_speed_rpm": (200.0, 3000.0, "r/min"),
    "fuel_density_kg_per_l": (0.5, 1.1, "kg/L"),
    "engine.fuel_cutoff_rpm": (0.0, 10_000.0, "r/min"),
    "standstill.drag_torque_nm": (0.0, 500.0, "N·m"),
}

#: set points of ``runs.csv`` (column: (low, high, unit)); a value outside refuses the row
RUN_INDEX_RANGES: dict[str, tuple[float, float, str]] = {
    "ratio": (0.05, 20.0, ""),
    "input_speed_rpm": (0.0, 30_000.0, "r/min"),
    "input_torque_nm": (0.0, 100_000.0, "N·m"),
    "output_speed_rpm": (0.0, 30_000.0, "r/min"),
}

#: largest constant speed a ``const<v>`` condition may name [km/h]
MAX_CONST_SPEED_KMH = 300.0


def _walk(obj: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _walk(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _walk(v, f"{prefix}.{i}" if prefix else str(i))
    else:
        yield prefix, obj


def _matches(path: str, pattern: str) -> bool:
    a, b = path.split("."), pattern.split(".")
    return len(a) == len(b) and all(q == "*" or p == q for p, q in zip(a, b))


def check_json_numbers(raw: dict, path: str | Path, ranges: dict[str, tuple[float, float, str]]) -> None:
    """Refuse a non-finite number anywhere in ``raw`` and a number outside ``ranges``.

    Raises
    ------
    InputError
        naming the file and every key at fault (dotted path, list items by index).
    """
    problems = []
    for key, v in _walk(raw):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        if not math.isfinite(v):
            problems.append(f"key '{key}': {v} is not a finite number")
            continue
        for pattern, (lo, hi, unit) in ranges.items():
            if _matches(key, pattern) and not lo <= v <= hi:
                u = f" {unit}" if unit else ""
                problems.append(f"key '{key}': {v:g}{u} is outside the physical range {lo:g}..{hi:g}{u}")
    if problems:
        raise InputError(path, "; ".join(problems))


def check_range(name: str, value: float, ranges: dict[str, tuple[float, float, str]]) -> None:
    """ValueError naming ``name`` when ``value`` lies outside its range in ``ranges``."""
    if name not in ranges:
        return
    lo, hi, unit = ranges[name]
    if not lo <= value <= hi:
        u = f" {unit}" if unit else ""
        raise ValueError(f"'{name}' = {value:g}{u} is outside the physical range {lo:g}..{hi:g}{u}")


def stated_numbers(extra: dict | None, key: str, names, source, expected: str) -> dict[str, float]:
    """A ``campaign.json`` key that maps some of ``names`` to numbers, as floats ({} when the key
    is absent); :class:`InputError` naming the key and saying ``expected`` for anything else.

    Parameters
    ----------
    extra : dict or None
        The document's keys beyond its schema (``CampaignMeta.model_extra``).
    key : str
        The key (``torque_range_nm``).
    names : collection of str
        The names the key may map.
    source : str or Path
        The file, for the message.
    expected : str
        What the key should hold, as the message says it (``{"input_torque_nm": <max |T| in N·m>}``).
    """
    raw = (extra or {}).get(key, {})
    if not isinstance(raw, dict) or any(
        k not in names or isinstance(v, bool) or not isinstance(v, (int, float)) for k, v in raw.items()
    ):
        raise InputError(source, f"key '{key}': expected {expected}")
    return {k: float(v) for k, v in raw.items()}
