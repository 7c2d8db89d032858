"""Model extensions for the named causes (step 4): registered variants, fitted on training data.

Each extension turns the fitted effect of its cause test (``causes.test_causes`` on the training
tests' samples only) into a changed driveline; ``for_test`` also receives the drum log, for the
initial conditions a forecast of that test needs (the oil temperature at its start). When more
than one cause is named, :func:`extend` applies all of them (a CVT-loss extension wraps the
loss the ones before it left, so the oil-temperature law is applied last).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from benchkit.io.drum import DrumLog
from benchkit.sim.model import Driveline
from benchkit.sim.oil import ThermalOil
from benchkit.sim.road import RoadLoad
from benchkit.sim.schedule import SpeedSchedule


@dataclass(frozen=True)
class Extension:
    """A named cause's model extension (an entry of :data:`EXTENSIONS`).

    Attributes
    ----------
    name : str
        The cause it extends the model for (``benchkit.diagnose.causes.CAUSES``).
    describe : callable
        The fitted effect (the cause test's ``effect``) -> one line saying what was changed.
    for_test : callable
        (driveline, effect, drum log, context) -> the extended driveline, for a forecast of that
        drum test.
    """

    name: str
    describe: Callable[[dict], str]
    for_test: Callable[[Driveline, dict, DrumLog, dict], Driveline]


EXTENSIONS: dict[str, Extension] = {}


def register(name: str, describe: str | Callable[[dict], str]):
    """A decorator registering its function as the extension ``name`` in :data:`EXTENSIONS`.

    Parameters
    ----------
    name : str
        The cause the extension is for.
    describe : str or callable
        A ``str.format`` template over the effect's keys (``"{weight:.3g}"``), or a function of
        the effect returning the line.

    Returns
    -------
    callable
        The decorator; it returns the function unchanged.
    """
    text = describe.format_map if isinstance(describe, str) else describe

    def deco(fn):
        EXTENSIONS[name] = Extension(name, text, fn)
        return fn

    return deco


@register(
    "road_load",
    "road load refitted: f0 {df0_n:+.1f} N, f1 {df1_n_per_kmh:+.3f} N/(km/h), f2 {df2_n_per_kmh2:+.5f} N/(km/h)^2",
)
def _road(dl: Driveline, e: dict, log: DrumLog, ctx: dict) -> Driveline:
    r = dl.road
    return replace(
        dl,
        road=RoadLoad(r.f0_n + e["df0_n"], r.f1_n_per_kmh + e["df1_n_per_kmh"], r.f2_n_per_kmh2 + e["df2_n_per_kmh2"]),
    )


@register("engine_map", "fuel map x (1 {bias:+.4f} {bias_per_load:+.4f} T/T_top)")
def _engine(dl: Driveline, e: dict, log: DrumLog, ctx: dict) -> Driveline:
    eng = dl.engine
    t_top = max(eng.max_torque_nm)
    z = [
        [f * (1.0 + e["bias"] + e["bias_per_load"] * t / t_top) for f, t in zip(row, eng.fuel_torques_nm)]
        for row in eng.fuel_g_per_s
    ]
    return replace(dl, engine=replace(eng, fuel_g_per_s=z))


@register(
    "ratio_tracking",
    "ratio schedule learned from the measured ratios: target input speed x "
    "exp({log_ratio_bias:+.4f} {log_ratio_per_kmh:+.5f} u)",
)
def _ratio(dl: Driveline, e: dict, log: DrumLog, ctx: dict) -> Driveline:
    s = dl.schedule
    z = [
        [n * float(np.exp(e["log_ratio_bias"] + e["log_ratio_per_kmh"] * v)) for n in row]
        for v, row in zip(s.vehicle_speeds_kmh, s.input_speed_rpm)
    ]
    return replace(
        dl, schedule=SpeedSchedule(s.vehicle_speeds_kmh, s.throttles_pct, z, source="learned from drum", axis=s.axis)
    )


def _oil_text(e: dict) -> str:
    text = f"CVT loss {e['no_load_change_per_k']:+.4f} (oil - 80 C) x the map's no-load loss, with benchkit's oil model"
    if "oil_heat_capacity_j_per_k" in e:
        text += (
            f" fitted to the training tests' oil temperatures (C {e['oil_heat_capacity_j_per_k']:.0f} J/K, "
            f"cooler {e['oil_cooler_w_per_k']:.0f} W/K + {e['oil_cooler_w_per_k_per_kmh']:.2f} W/K per km/h; "
            f"rms {e['oil_fit_rms_k']:.1f} K)"
        )
    return text + ", started at each test's measured oil temperature"


def oil_law(dl: Driveline, e: dict, initial_c: float = ThermalOil.initial_c) -> Driveline:
    """``dl`` with the kernel's no-load oil law, loss + k (oil - 80 °C) L0(i, n), k =
    ``e["no_load_change_per_k"]`` (``causes.no_load_torque_effects``), and the oil model of ``e``
    (fitted on the training tests, ``diagnose.oil_fit``; else benchkit's defaults) started at
    ``initial_c`` [°C]."""
    oil = ThermalOil(initial_c=initial_c)
    if "oil_heat_capacity_j_per_k" in e:
        oil = ThermalOil(
            initial_c=initial_c,
            heat_capacity_j_per_k=e["oil_heat_capacity_j_per_k"],
            cooler_w_per_k=e["oil_cooler_w_per_k"],
            cooler_w_per_k_per_kmh=e["oil_cooler_w_per_k_per_kmh"],
        )
    return replace(
        dl, oil=oil, oil_loss_per_k=float(e["no_load_change_per_k"]), oil_loss_ref_c=80.0, oil_loss_law="no_load"
    )


@register("oil_temperature", _oil_text)
def _oil(dl: Driveline, e: dict, log: DrumLog, ctx: dict) -> Driveline:
    return oil_law(dl, e, initial_c=float(log.channels["oil_temp_c"][0]))


@register(
    "speed_interpolation", "CVT loss varying across speed: piecewise map + {weight:.3g} x (interpolated - piecewise)"
)
def _interp(dl: Driveline, e: dict, log: DrumLog, ctx: dict) -> Driveline:
    # the kernel's loss law: max(0, L_rule + w (L_interpolated - L_rule)) on the same map tables
    return replace(dl, loss_interp_weight=float(e["weight"]))


#: the order :func:`extend` applies extensions in: the oil-temperature law scales whatever loss
#: function the driveline has by then, so it comes after the in-band speed dependence
APPLY_ORDER = ("road_load", "engine_map", "ratio_tracking", "speed_interpolation", "oil_temperature")


def extend(dl: Driveline, named: list, log: DrumLog, ctx: dict) -> Driveline:
    """``dl`` with the extension of every cause test in ``named`` (objects with ``cause`` and
    ``effect``) applied, for a forecast of the test ``log``."""
    for c in sorted(named, key=lambda c: APPLY_ORDER.index(c.cause)):
        dl = EXTENSIONS[c.cause].for_test(dl, c.effect, log, ctx)
    return dl
