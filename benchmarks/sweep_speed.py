"""Benchmark: a 1,000-variant sweep over NEDC on each backend, and the speed-up from 1 to 2 workers.

The sweep: final-drive ratio 4.6..6.6 (10 values) x test mass 1500..1950 kg (10) x CVT loss
between the lower- and upper-bound maps (10 values of loss_blend) on the paper car with the
bundled sample's map, chunks chosen automatically. Every configuration starts from an empty
result store; the base car (and its generated schedule) is built once, outside the timing.
A started Dask LocalCluster's start-up is timed separately from its sweep. The compiled kernel
is loaded once before any timing. Each configuration runs ``--repeats`` times (each from an
empty store); the median wall time is reported, with the min and max. The result tables of all
runs are compared row by row (they must be identical).

Usage: python benchmarks/sweep_speed.py [--variants 1000] [--processed processed]
       [--configs inprocess processes:1 processes:2 dask:1 dask:2]
(needs `make pipeline` first, for processed/paper-sample/maps/).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchkit.backends import get_backend
from benchkit.sweep.base import build_base
from benchkit.sweep.run import run_sweep
from benchkit.sweep.spec import read_spec
from benchkit.sweep.store import ResultStore


def spec_text(processed: Path, n_side: int) -> str:
    return f'''name = "bench"
[base]
preset = "paper-car"
processed = "{processed.resolve()}"
campaign = "paper-sample"
[run]
cycles = ["nedc"]
[parameters]
final_drive_ratio = {{ min = 4.6, max = 6.6, num = {n_side} }}
mass_kg = {{ min = 1500, max = 1950, num = {n_side} }}
loss_blend = {{ min = -1, max = 1, num = {n_side} }}
'''


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", type=int, default=1000, help="a cube: rounded to n_side**3")
    ap.add_argument("--processed", default="processed")
    ap.add_argument("--configs", nargs="+", default=["inprocess", "processes:1", "processes:2", "dask:1", "dask:2"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args()
    n_side = max(1, round(args.variants ** (1 / 3)))
    tmp = Path(tempfile.mkdtemp(prefix="bk-sweep-bench-"))
    (tmp / "bench.toml").write_text(spec_text(Path(args.processed), n_side))
    spec = read_spec(tmp / "bench.toml")
    t = time.perf_counter()
    base = build_base(spec)
    from benchkit.sim.compiled import warm_up

    warm_up()
    print(f"{n_side ** 3} variants over NEDC; base car built in {time.perf_counter() - t:.1f} s; "
          f"{os.cpu_count()} CPU cores")
    rows, tables = [], {}
    for cfg in args.configs:
        name, _, w = cfg.partition(":")
        t = time.perf_counter()
        be = get_backend(name, workers=int(w or 0), scheduler="local-cluster" if name == "dask" else None)
        startup = time.perf_counter() - t
        walls = []
        with be:
            for rep in range(args.repeats):
                t = time.perf_counter()
                res = run_sweep(spec, be, ResultStore(tmp / f"store-{cfg.replace(':', '-')}-{rep}"), base=base)
                walls.append(time.perf_counter() - t)
                tables[f"{cfg}#{rep}"] = res.table
        wall = float(np.median(walls))
        rows.append({"config": cfg, "backend": name, "workers": be.workers, "tasks": res.tasks, "failed": res.failed,
                     "startup_s": round(startup, 2), "wall_s": round(wall, 2), "wall_min_s": round(min(walls), 2),
                     "wall_max_s": round(max(walls), 2), "ms_per_variant": round(1000 * wall / res.rows, 1)})
        print(rows[-1], flush=True)
    ref_cfg = next(iter(tables))
    same = {cfg: bool(tables[cfg].equals(tables[ref_cfg])) for cfg in tables}
    df = pd.DataFrame(rows)
    print()
    cols = list(df.columns)
    print("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in df.itertuples(index=False):
        print("| " + " | ".join(str(x) for x in r) + " |")
    speedups = {}
    for name in ("processes", "dask"):
        one, two = df[df["config"] == f"{name}:1"], df[df["config"] == f"{name}:2"]
        if len(one) and len(two):
            speedups[name] = round(float(one["wall_s"].iloc[0] / two["wall_s"].iloc[0]), 2)
            print(f"{name}: speed-up from 1 to 2 workers {speedups[name]:.2f}x (target >= 1.7x)")
    print(f"identical to {ref_cfg}, row by row: {same}")
    if args.json:
        Path(args.json).write_text(json.dumps({"variants": n_side ** 3, "rows": rows, "speedup_1_to_2": speedups,
                                               "identical": same}, indent=2) + "\n")


if __name__ == "__main__":
    main()
