"""The virtual drum test: an independent car on a chassis dynamometer, writing data-contract folders.

The car (``benchkit.virtual.car``), its simulation (``drum_sim``), driver (``drum_driver``),
CVT loss (``cvt_loss``: the virtual rig's physical unit, ``truth.PaperLikeTruth``) and cycle
reader (``drum_cycles``) share no code with benchkit's forward model: this package imports
nothing from ``benchkit.sim``, ``benchkit.maps``, ``benchkit.diagnose`` or ``benchkit.reduce``
(``tests/virtual`` enforces it). A folder (data contract section 2) holds ``vehicle.json`` with
the car's stated numbers and its ``engine_fuel_map.csv``, ``engine_full_load.csv`` and
``cvt_schedule.csv`` (the TCU's table over vehicle speed and throttle, Eq. 46), ``tests.csv``
and CAN-style logs at 10 Hz with sensor noise.

Hidden effects (size 0: off), each in a form unlike the extension ``benchkit diagnose`` fits:

``oil_temperature`` (s)
    CVT loss L(80 °C) + s (L(theta) - L(80 °C)) with the truth's viscosity law and the car's own
    lumped oil model warming from each test's start temperature (69..85 °C); s = 1 is the
    physical coupling. With s = 0 the unit loses what the bench measured at 80 °C.
``ratio_tracking`` (r)
    the TCU runs a table other than the one written to ``cvt_schedule.csv``: its target input
    speed is the written one x (1 + r g(u)), g = 1 up to 60 km/h falling to 0.5 at 120 km/h.
``speed_interpolation`` (k)
    loss L(n) + k (L(n) - L(n_band)): the truth's continuous speed law amplified between the
    bench speeds, zero at them (the bench map is unchanged).
``engine_map`` (b)
    the real engine burns fuel x (1 + b w(n)), w = 1.6 - n / 4000 r/min clipped to 0.5..1.5:
    more at low engine speed, whatever the load.
``road_load`` (e)
    the real road load (1 + e) F(u) + e f0 sqrt(u / 50 km/h): a term outside the polynomial of
    ``vehicle.json``.

``virtual_truth.json`` (never read by ``benchkit diagnose``) keeps the effects and, per test,
the noise-free fuel consumption with the effects and without them (the same test driven by the
nominal car from the same oil start temperature).
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.io.fileset import staged_folder
from benchkit.virtual import car as C
from benchkit.virtual.cvt_loss import BENCH_OIL_C, BENCH_SPEEDS_RPM, CvtLoss
from benchkit.virtual.drum_cycles import trace
from benchkit.virtual.drum_sim import CarTruth, Run, real_tcu, simulate

__all__ = [
    "BENCH_OIL_C",
    "BENCH_SPEEDS_RPM",
    "EFFECTS",
    "PAPER_CONDITIONS",
    "STANDSTILL_MODES",
    "DrumConfig",
    "DrumEffects",
    "car_truth",
    "write_drum_folder",
]

STANDSTILL_MODES = ("drive", "neutral")


@dataclass(frozen=True)
class DrumEffects:
    """Sizes of the hidden effects (0: off); see the module docstring."""

    oil_temperature: float = 0.0
    ratio_tracking: float = 0.0
    speed_interpolation: float = 0.0
    engine_map: float = 0.0
    road_load: float = 0.0

    def only(self, name: str) -> DrumEffects:
        """The effects with every one but ``name`` off."""
        return DrumEffects(**{name: getattr(self, name)})


#: the hidden effects' names, in the order of :class:`DrumEffects`
EFFECTS = tuple(f.name for f in fields(DrumEffects))


#: the paper's conditions (Tables 4 and 5): cycles with the human driver, constant speeds both ways
PAPER_CONDITIONS = (
    ("nedc", "driver"),
    ("hwfet", "driver"),
    ("const60", "cruise"),
    ("const60", "driver"),
    ("const90", "cruise"),
    ("const90", "driver"),
    ("const120", "cruise"),
    ("const120", "driver"),
)


@dataclass(frozen=True)
class DrumConfig:
    """One drum folder: the hidden effects, the tests, the seed and the sensor noise.

    ``standstill`` is what the car does standing with the brake held, written to
    ``vehicle.json`` (contract section 3): ``drive`` (the converter stalls against the held
    car, the contract's default) or ``neutral`` (the forward clutch opens and the engine idles
    against ``standstill_drag_nm`` [N·m] at the pump).
    """

    effects: DrumEffects = field(default_factory=DrumEffects)
    conditions: tuple[tuple[str, str], ...] = PAPER_CONDITIONS
    seed: int = 7
    oil_start_c: tuple[float, float] = (69.0, 85.0)  # uniform range of a test's start temperature
    fuel_noise_rel: float = 0.01  # CAN fuel-rate noise, relative standard deviation per sample
    torque_noise_nm: float = 1.0
    standstill: str = "drive"
    standstill_drag_nm: float = 5.0
    #: the car's CVT: a paper-like unit of the virtual rig (``benchkit.virtual.truth.TRUTHS``), so
    #: that two drum cars can differ by their CVT alone (``benchkit compare``'s test)
    cvt: str = "paper"

    def __post_init__(self):
        from benchkit.virtual.truth import TRUTHS

        if self.cvt not in TRUTHS:
            raise ValueError(f"unknown CVT unit {self.cvt!r}; one of {sorted(TRUTHS)}")
        if self.standstill not in STANDSTILL_MODES:
            raise ValueError(f"standstill must be one of {STANDSTILL_MODES}, not {self.standstill!r}")

    @property
    def standstill_doc(self) -> dict:
        if self.standstill == "neutral":
            return {"mode": "neutral", "drag_torque_nm": self.standstill_drag_nm}
        return {"mode": "drive"}


def car_truth(effects: DrumEffects, cfg: DrumConfig | None = None) -> CarTruth:
    """The car with ``effects`` (its TCU runs :func:`drum_sim.real_tcu` of the written table)."""
    cfg = cfg or DrumConfig()
    return CarTruth(
        engine=C.build_engine(),
        tcu=real_tcu(C.tcu_table(), effects.ratio_tracking),
        loss=CvtLoss(effects.oil_temperature, effects.speed_interpolation, cfg.cvt),
        engine_bias=effects.engine_map,
        road_error=effects.road_load,
        standstill_mode=cfg.standstill,
        standstill_drag_nm=cfg.standstill_drag_nm,
    )


def drive(car: CarTruth, condition: str, mode: str, oil_start_c: float) -> Run:
    """One test of ``condition`` in ``mode`` (noise-free)."""
    t, v = trace(condition)
    return simulate(car, t, v, mode, oil_start_c, const=condition.strip().lower().startswith("const"))


def _drive_truth(effects: DrumEffects, cfg: DrumConfig, condition: str, mode: str, oil_start_c: float) -> Run:
    """:func:`drive` of the car with ``effects``, built here (in a worker: nothing large is pickled)."""
    return drive(car_truth(effects, cfg), condition, mode, oil_start_c)


@contextmanager
def _second_process(wanted: bool):
    """A one-worker process pool where ``wanted`` and the machine has a second core, else None:
    the folder's effect-free reference runs go there while this process drives the car with the
    effects, started as benchkit's worker processes are (``backends.local.process_context``)."""
    if not wanted or (os.cpu_count() or 1) < 2:
        yield None
        return
    from benchkit.backends.local import process_context

    with ProcessPoolExecutor(max_workers=1, mp_context=process_context()) as pool:
        yield pool


def _noisy(log: dict, rng: np.random.Generator, cfg: DrumConfig) -> pd.DataFrame:
    n = len(log["time_s"])
    v = log["vehicle_speed_kmh"]
    return pd.DataFrame(
        {
            "time_s": np.round(log["time_s"], 3),
            "vehicle_speed_kmh": np.round(np.maximum(v + rng.normal(0, 0.05, n), 0.0), 3),
            "engine_speed_rpm": np.round(np.maximum(log["engine_speed_rpm"] + rng.normal(0, 2.0, n), 0.0), 1),
            "engine_torque_nm": np.round(log["engine_torque_nm"] + rng.normal(0, cfg.torque_noise_nm, n), 2),
            "throttle_pct": np.round(np.clip(log["throttle_pct"], 0, 100), 2),
            "cvt_ratio": np.round(log["cvt_ratio"], 4),
            "oil_temp_c": np.round(log["oil_temp_c"] + rng.normal(0, 0.1, n), 2),
            "fuel_rate_lph": np.round(
                np.maximum(log["fuel_rate_lph"] * rng.normal(1.0, cfg.fuel_noise_rel, n), 0.0), 4
            ),
            "tcc_locked": log["tcc_locked"].astype(int),
            "distance_km": np.round(log["distance_km"], 5),
        }
    )


def _measured_l_per_100km(log: dict) -> float:
    """The contract's measure (section 2) on the noise-free log: trapezoid of fuel over the last distance."""
    fuel_l = float(np.trapezoid(log["fuel_rate_lph"], log["time_s"])) / 3600.0
    return 100.0 * fuel_l / float(log["distance_km"][-1])


def write_car(folder: Path, cfg: DrumConfig) -> None:
    """``vehicle.json`` and the files it names, from ``benchkit.virtual.car``'s numbers."""
    fuel_csv, full_csv = C.engine_csvs(C.build_engine())
    (folder / "engine_fuel_map.csv").write_text(fuel_csv)
    (folder / "engine_full_load.csv").write_text(full_csv)
    (folder / "cvt_schedule.csv").write_text(C.schedule_csv(C.tcu_table()))
    (folder / "vehicle.json").write_text(json.dumps(C.vehicle_doc(cfg.standstill_doc), indent=2) + "\n")


def write_drum_folder(cfg: DrumConfig, folder: str | Path, *, overwrite: bool = False) -> dict:
    """Write a drum folder for ``cfg`` (assembled beside it, then renamed into place)."""
    folder = Path(folder)
    for cond, mode in cfg.conditions:  # fail before any work on a condition the drum cannot drive
        trace(cond)
        if mode not in ("driver", "cruise"):
            raise ValueError(f"unknown drive mode '{mode}'; choose driver or cruise")
    any_effect = any(getattr(cfg.effects, e) for e in EFFECTS)
    with (
        staged_folder(folder, overwrite=overwrite, what="drum folder") as tmp,
        _second_process(any_effect) as pool,
    ):
        (tmp / "tests").mkdir()
        write_car(tmp, cfg)
        rng = np.random.default_rng(cfg.seed)
        car = car_truth(cfg.effects, cfg)
        rows: list[dict[str, str | int]] = []
        truth: list[dict[str, object]] = []
        for k, (cond, mode) in enumerate(cfg.conditions):
            start = float(rng.uniform(*cfg.oil_start_c))
            # the same car without the effects, for the truth's effect size: in the second
            # process while this one drives (the same deterministic runs either way)
            ref = pool.submit(_drive_truth, DrumEffects(), cfg, cond, mode, start) if pool is not None else None
            r = drive(car, cond, mode, start)
            if ref is not None:
                r0 = ref.result()
            else:
                r0 = _drive_truth(DrumEffects(), cfg, cond, mode, start) if any_effect else r
            name = f"tests/{cond}_{mode}_{k + 1}.csv"
            _noisy(r.log, rng, cfg).to_csv(tmp / name, index=False)
            rows.append(
                {
                    "file": name,
                    "condition": cond,
                    "mode": mode,
                    "repeat": 1 + sum(1 for x in rows if (x["condition"], x["mode"]) == (cond, mode)),
                }
            )
            with_, without = _measured_l_per_100km(r.log), _measured_l_per_100km(r0.log)
            truth.append(
                {
                    "file": name,
                    "condition": cond,
                    "mode": mode,
                    "oil_start_c": start,
                    "l_per_100km": with_,
                    "l_per_100km_without_effects": without,
                    "effect_pct": 100.0 * (with_ - without) / without,
                    "oil_temp_range_c": [float(r.log["oil_temp_c"].min()), float(r.log["oil_temp_c"].max())],
                }
            )
        pd.DataFrame(rows).to_csv(tmp / "tests.csv", index=False)
        (tmp / "virtual_truth.json").write_text(
            json.dumps(
                {
                    "effects": asdict(cfg.effects),
                    "cvt": cfg.cvt,
                    "seed": cfg.seed,
                    "standstill": cfg.standstill_doc,
                    "drum": "benchkit.virtual independent car (no benchkit.sim code)",
                    "tests": truth,
                },
                indent=2,
            )
            + "\n"
        )
    return {"path": str(folder), "tests": len(rows), "effects": asdict(cfg.effects), "truth": truth}
