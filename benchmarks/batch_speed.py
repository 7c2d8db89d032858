"""Benchmark: a 1,000-variant batch (mass sweep x loss between the bound maps) over NEDC against
one single forecast, on the bundled sample's map, in one run.

Usage: python benchmarks/batch_speed.py [--variants 1000] [--processed processed]
(needs `make pipeline` first, for processed/paper-sample/maps/).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchkit.maps.artefact import find_artefact
from benchkit.maps.lookup import MapLookup
from benchkit.sim.batch import simulate_batch
from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import simulate
from benchkit.sim.presets import paper_car


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", type=int, default=1000)
    ap.add_argument("--processed", default="processed")
    args = ap.parse_args()
    art = find_artefact(args.processed, "paper-sample")
    look = {b: MapLookup(art.maps, "piecewise", bound=b).torque_loss_nm for b in ("mean", "lower", "upper")}
    car = paper_car(look["mean"])
    cyc = get_cycle("nedc")
    simulate(car, cyc, "driver")  # warm-up
    t0 = time.perf_counter()
    single = simulate(car, cyc, "driver")
    t_single = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    nv = args.variants
    mass = car.mass_kg + rng.uniform(-200, 300, nv)
    blend = rng.uniform(-1, 1, nv)
    print("| run | variants | wall time | L/100 km |\n|---|---|---|---|")
    print(f"| single NEDC forecast (simulate, compiled kernel) | 1 | {t_single:.3f} s | {single.l_per_100km:.3f} |")
    for label, kw in (("mass sweep", {"mass_kg": mass}),
                      ("mass x loss between the bound maps", {"mass_kg": mass, "loss_blend": blend,
                                                               "lower_loss": look["lower"], "upper_loss": look["upper"]})):
        t0 = time.perf_counter()
        b = simulate_batch(car, cyc, "driver", **kw)
        t_batch = time.perf_counter() - t0
        print(f"| batch over NEDC, {label} | {nv} | {t_batch:.2f} s = {t_batch / t_single:.1f} x the single run "
              f"({1000 * t_batch / nv:.1f} ms per variant) | {b['l_per_100km'].min():.3f} .. {b['l_per_100km'].max():.3f} |")


if __name__ == "__main__":
    main()
