"""The oil-temperature model fitted to the training tests' logged oil temperatures.

The drum logs carry the oil temperature (``oil_temp_c``). The ``oil_temperature`` extension
forecasts a test with benchkit's lumped oil model (``benchkit.sim.oil.ThermalOil``) started at
the test's measured start temperature; how fast the oil warms and where it settles depend on the
car's heat capacity and cooling, which no bench test measures. So they are fitted here, on the
training tests only (never on a held-out test): each candidate model drives the simulator over
each training test's cycle, and the candidate whose oil temperature follows the logged one best
(least mean squared difference over all training samples) is kept.

Fitted: the heat capacity C [J/K], the cooler's conductance below its thermostat G_a [W/K] and
the air stream's share per km/h g_u [W/(K km/h)] (on a grid; the model's other parameters keep
their defaults). The grid spans what a car's transmission fluid and cooler give: 6..18 kJ/K for
5..10 L of fluid with the wetted steel, 5..40 W/K for the case and a cooler at low air speed.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import product

import numpy as np

from benchkit.io.drum import DrumLog
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.model import Driveline
from benchkit.sim.oil import ThermalOil

HEAT_CAPACITY_J_PER_K = (6000.0, 9000.0, 13000.0, 18000.0)
COOLER_W_PER_K = (5.0, 10.0, 20.0, 40.0)
AIR_W_PER_K_PER_KMH = (0.0, 0.15, 0.3)


def oil_trace_error_k2(dl: Driveline, oil: ThermalOil, logs: list[DrumLog]) -> float:
    """Mean squared difference [K²] between the simulated and the logged oil temperature over
    every sample of ``logs``, each test simulated from its logged start temperature."""
    sse, n = 0.0, 0
    for log in logs:
        ch = log.channels
        measured = ch["oil_temp_c"]
        s = simulate(
            replace(dl, oil=replace(oil, initial_c=float(measured[0]))), get_cycle(log.condition), log.mode
        ).series
        sim = np.interp(ch["time_s"], s["time_s"].to_numpy(), s["oil_temp_c"].to_numpy())
        ok = np.isfinite(measured) & np.isfinite(sim)
        sse += float(np.sum((sim[ok] - measured[ok]) ** 2))
        n += int(ok.sum())
    return sse / n if n else float("inf")


def fit_thermal_oil(dl: Driveline, train: list[DrumLog]) -> tuple[ThermalOil, float]:
    """The grid's oil model that follows the training tests' logged oil temperatures best, and
    its root-mean-square difference [K]. ``dl`` carries the loss's oil law to warm the oil with."""
    base = dl.oil if dl.oil is not None else ThermalOil()
    best, best_err = base, float("inf")
    for c, g, gu in product(HEAT_CAPACITY_J_PER_K, COOLER_W_PER_K, AIR_W_PER_K_PER_KMH):
        cand = replace(base, heat_capacity_j_per_k=c, cooler_w_per_k=g, cooler_w_per_k_per_kmh=gu)
        err = oil_trace_error_k2(dl, cand, train)
        if err < best_err:
            best, best_err = cand, err
    if not np.isfinite(best_err):
        raise ValueError("no training test has a logged oil temperature to fit the oil model to")
    return best, float(np.sqrt(best_err))


__all__ = ["fit_thermal_oil", "oil_trace_error_k2"]
