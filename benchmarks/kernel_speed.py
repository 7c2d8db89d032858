"""Benchmark: the time loop against a previous version of it, side by side in one process.

The previous kernel is read from git (``--previous``, default ``32e2d57``: the two-copy loop and
kernel before the one-source simulator), loaded as a module of its own, and given the same
driveline's tables in its positional layout. Both run the same car (the paper car on the
sample campaign's piecewise map), the same schedule table and cycle; the previous kernel looks
the table up by pedal, the current one by throttle (Eq. 46), so the fuel figures differ and only
the times compare. Timed, interleaved round by round so background load hits both alike:

* one UDDS forecast with its series (median of ``--repeats``);
* a 1,000-variant NEDC batch (mass x loss blend), on 1 and 2 threads.

Usage (repository root, after ``make pipeline`` or with ``--campaign-folder``):

    .venv/bin/python benchmarks/kernel_speed.py [--repeats 20] [--processed processed] [--json out.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def load_previous(rev: str):
    """The kernel module at git revision ``rev``, as a module of its own."""
    src = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:src/benchkit/sim/kernel.py"], check=True,
                         capture_output=True, text=True).stdout
    d = Path(tempfile.mkdtemp(prefix="bk-prev-kernel-"))
    (d / "bk_prev_kernel.py").write_text(src)
    spec = importlib.util.spec_from_file_location("bk_prev_kernel", d / "bk_prev_kernel.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bk_prev_kernel"] = mod
    spec.loader.exec_module(mod)
    return mod


def previous_inputs(car, cyc_in, veh, drv, eng, tcv, sch, maps):
    """The current records in the previous kernel's positional tuples."""
    v = (veh.wheel_radius_m, veh.j_cvt_output_kgm2, veh.n_wheels, veh.j_wheel_kgm2, veh.j_engine_kgm2,
         veh.j_cvt_input_kgm2, veh.tcc_lock_kmh, veh.tcc_unlock_kmh, veh.ratio_rate_per_s, veh.peak_power_w,
         veh.peak_torque_nm, veh.fuel_density_kg_per_l)
    e = car.engine
    f = np.ascontiguousarray
    old_eng = (f(e.speeds_rpm, dtype=float), f(e.max_torque_nm, dtype=float), f(e.motoring_torque_nm, dtype=float),
               *tuple(eng)[3:])  # the previous kernel took T_max and T_M, not the throttle table
    return v, tuple(drv), tuple(cyc_in), old_eng, tuple(tcv), tuple(sch)[:3], tuple(maps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--variants", type=int, default=1000)
    ap.add_argument("--previous", default="32e2d57")
    ap.add_argument("--processed", default=str(REPO / "processed"))
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()

    from benchkit.maps.artefact import find_artefact
    from benchkit.maps.lookup import MapLookup
    from benchkit.sim import compiled
    from benchkit.sim.cycles import get_cycle
    from benchkit.sim.presets import paper_car

    art = find_artefact(args.processed, "paper-sample")
    look = {b: MapLookup(art.maps, "piecewise", bound=b).torque_loss_nm for b in ("mean", "lower", "upper")}
    car = paper_car(look["mean"])
    prev = load_previous(args.previous)
    from benchkit.sim import kernel as cur

    rows = {}
    for cname, mode in (("udds", "driver"), ("nedc", "driver")):
        cyc = compiled.cycle_inputs(get_cycle(cname), mode, 0.1)
        veh, drv, eng, tcv, sch, oil = compiled.model_inputs(car, mode)
        maps1 = compiled.stacked_tables(look["mean"])
        maps3 = compiled.stacked_tables(look["mean"], look["lower"], look["upper"])
        mp1, mp3 = compiled.map_input(maps1), compiled.map_input(maps3)
        p1 = previous_inputs(car, cyc, veh, drv, eng, tcv, sch, maps1)
        p3 = previous_inputs(car, cyc, veh, drv, eng, tcv, sch, maps3)
        par1 = compiled.base_parameters(car)
        rng = np.random.default_rng(0)
        parn = compiled.base_parameters(car, args.variants)
        parn[:, 0] += rng.uniform(-200, 300, args.variants)
        parn[:, 4] = rng.uniform(-1, 1, args.variants)
        cases = {
            "single run with series": (
                lambda: cur.run_variants(par1, veh, drv, cyc, eng, tcv, sch, mp1, oil, True),
                lambda: prev.run_variants(par1, *p1, True)),
        }
        if cname == "nedc":
            cases[f"{args.variants}-variant batch, 1 thread"] = (
                lambda: cur.run_variants(parn, veh, drv, cyc, eng, tcv, sch, mp3, oil, False),
                lambda: prev.run_variants(parn, *p3, False))
            import numba

            numba.set_num_threads(2)
            cases[f"{args.variants}-variant batch, 2 threads"] = (
                lambda: cur.run_variants_threaded(parn, veh, drv, cyc, eng, tcv, sch, mp3, oil),
                lambda: prev.run_variants_threaded(parn, *p3))
        for label, (f_cur, f_prev) in cases.items():
            f_cur(), f_prev()  # compile / load from cache
            n = args.repeats if "single" in label else 3
            t_cur, t_prev = [], []
            for _ in range(n):
                for f, acc in ((f_cur, t_cur), (f_prev, t_prev)):
                    t0 = time.perf_counter()
                    f()
                    acc.append(time.perf_counter() - t0)
            rows[f"{cname}: {label}"] = {"current_s": statistics.median(t_cur), "previous_s": statistics.median(t_prev),
                                         "repeats": n}
    print("| case | previous kernel | one-source kernel | ratio |\n|---|---|---|---|")
    for k, r in rows.items():
        print(f"| {k} | {1000 * r['previous_s']:.2f} ms | {1000 * r['current_s']:.2f} ms | "
              f"{r['current_s'] / r['previous_s']:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
