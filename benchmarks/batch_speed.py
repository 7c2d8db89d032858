"""Benchmark: a 1,000-variant batch (mass sweep x loss between the bound maps) over NEDC against
one single forecast, on the bundled sample's map, in one run.

The single forecast is ``simulate`` (compiled kernel, series, audit), the median of 11 runs;
each batch runs once on one thread and once on every core (``threads``), with the same numbers.

Usage: python benchmarks/batch_speed.py [--variants 1000] [--processed processed]
(needs `make pipeline` first, for processed/paper-sample/maps/).
"""

from __future__ import annotations

import argparse
import os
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
    times = []
    for _ in range(11):
        t0 = time.perf_counter()
        single = simulate(car, cyc, "driver")
        times.append(time.perf_counter() - t0)
    t_single = float(np.median(times))
    cores = len(os.sched_getaffinity(0))
    simulate_batch(car, cyc, "driver", mass_kg=np.full(2, car.mass_kg), threads=cores)  # load the threaded kernel
    rng = np.random.default_rng(0)
    nv = args.variants
    mass = car.mass_kg + rng.uniform(-200, 300, nv)
    blend = rng.uniform(-1, 1, nv)
    print("| run | variants | wall time | L/100 km |\n|---|---|---|---|")
    print(f"| single NEDC forecast (simulate, compiled kernel; median of 11) | 1 | {1000 * t_single:.1f} ms "
          f"| {single.l_per_100km:.3f} |")
    for label, kw in (("mass sweep", {"mass_kg": mass}),
                      ("mass x loss between the bound maps", {"mass_kg": mass, "loss_blend": blend,
                                                               "lower_loss": look["lower"], "upper_loss": look["upper"]})):
        for threads in (1, cores):
            t0 = time.perf_counter()
            b = simulate_batch(car, cyc, "driver", threads=threads, **kw)
            t_batch = time.perf_counter() - t0
            print(f"| batch over NEDC, {label}, {threads} thread(s) | {nv} | {t_batch:.2f} s = "
                  f"{t_batch / t_single:.0f} x the single run ({1000 * t_batch / nv:.2f} ms per variant) "
                  f"| {b['l_per_100km'].min():.3f} .. {b['l_per_100km'].max():.3f} |")


if __name__ == "__main__":
    main()
