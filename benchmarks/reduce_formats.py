"""Benchmark: `benchkit reduce` of the bundled campaign written as MDF4 and as CSV, against the
bare read of the same files by asammdf and pyarrow, on 1 and 2 processes, beside the previous code.

Usage: python benchmarks/reduce_formats.py [--previous REV] [--repeat 3] [--scale 1] [--formats mf4 csv]
                                           [--workdir /tmp/benchkit-formats] [--json out.json]

``reduce`` is this tree's ``reduce_campaign``, ``before`` that of benchkit at ``--previous``
(default ``integ``, extracted by benchmarks/previous.py), each in a fresh subprocess.

Each measurement runs in a fresh subprocess; imports are not timed on either side. As in
``reduce_speed.py``, the children run as a user's command does, with Python's bytecode cache and
benchkit's code-index cache written (``PYTHONDONTWRITEBYTECODE`` dropped; one warm-up run of each
side per format first), and the three modes are interleaved ``--repeat`` times (medians). The bare MDF4
read opens every file with ``asammdf.MDF`` and takes the run's channels with ``MDF.select``; the
bare CSV read is ``pyarrow.csv.read_csv`` of every file. On 2 processes the files are spread
over a process pool of 2 (its start-up is timed, as the reducer's is). Wall time and CPU time
(of the process and its workers) are both reported: on a shared machine the CPU time is the
steadier figure. Target: reduce / bare <= 1.5.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

CHILD = r'''
import json, resource, sys, time
from pathlib import Path
mode, fmt, procs, folder, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), Path(sys.argv[4]), sys.argv[5]
import pandas as pd, pyarrow.csv as pacsv, asammdf
if mode == "before":
    sys.path.insert(0, sys.argv[6])
    from bk_prev.reduce.campaign import ReduceSettings, reduce_campaign
else:
    from benchkit.reduce.campaign import ReduceSettings, reduce_campaign
from benchkit.io.run_log import CHANNELS_BY_KIND
index = pd.read_csv(folder / "runs.csv")
meta = json.loads((folder / "campaign.json").read_text())
names = {k: [meta.get("channel_map", {}).get(c, {}).get("channel", c) for c in v if c != "time_s"]
         for k, v in CHANNELS_BY_KIND.items()}
jobs = [(str(folder / f), names[k]) for f, k in zip(index["file"], index["kind"])]

def bare(chunk):
    n = 0
    for f, chans in chunk:
        if fmt == "mf4":
            with asammdf.MDF(f) as m:
                n += sum(len(s.samples) for s in m.select(chans))
        else:
            n += pacsv.read_csv(f, read_options=pacsv.ReadOptions(use_threads=False)).num_rows
    return n

def cpu():
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime

t0, c0 = time.perf_counter(), cpu()
if mode == "bare" and procs == 1:
    n = bare(jobs)
elif mode == "bare":
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(procs, mp_context=mp.get_context("fork")) as ex:
        n = sum(ex.map(bare, [jobs[k::procs * 8] for k in range(procs * 8)]))
else:
    res = reduce_campaign(folder, out, ReduceSettings(workers=procs))
    assert res.error is None and res.n_excluded == 0, (res.error, res.excluded[:3])
    n = res.n_points
print(json.dumps({"seconds": time.perf_counter() - t0, "cpu_seconds": cpu() - c0, "n": n}))
'''


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/benchkit-formats"))
    ap.add_argument("--json", type=Path, default=None, help="Also write the figures to this JSON file.")
    ap.add_argument("--previous", default="integ", help="The git revision to compare with (default: integ).")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scale", type=int, default=1, help="The sample campaign x this many repeats (default 1).")
    ap.add_argument("--formats", nargs="+", default=["mf4", "csv"], choices=["mf4", "csv"])
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from previous import extract

    from benchkit.virtual.rig import RigConfig, write_campaign

    prev_root = str(extract(args.previous))

    results = {}
    for fmt in args.formats:
        folder = args.workdir / "raw" / (fmt if args.scale == 1 else f"x{args.scale}-{fmt}")
        if not folder.exists():
            t0 = time.perf_counter()
            write_campaign(RigConfig.for_truth("paper", file_format=fmt, scale=args.scale), folder)
            print(f"wrote {folder} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        def child(mode: str, procs: int, out: Path) -> dict:
            got = subprocess.run([sys.executable, "-c", CHILD, mode, fmt, str(procs), str(folder), str(out), prev_root],
                                 capture_output=True, text=True, check=True, env=env)
            return json.loads(got.stdout.strip().splitlines()[-1])

        for mode in ("reduce", "before"):  # warm-up: the caches a user's second command finds
            child(mode, 1, args.workdir / "processed" / f"warm-up-{fmt}-{mode}")
        for procs in (1, 2):
            row: dict = {}
            runs: dict[str, list[dict]] = {}
            for _ in range(args.repeat):
                for mode in ("bare", "reduce", "before"):
                    runs.setdefault(mode, []).append(child(mode, procs, args.workdir / "processed" / f"{fmt}-{procs}-{mode}"))
            for mode, got in runs.items():
                row[mode] = statistics.median(g["seconds"] for g in got)
                row[f"{mode}_cpu"] = statistics.median(g["cpu_seconds"] for g in got)
            row["ratio"] = row["reduce"] / row["bare"]
            row["runs"] = len(pd.read_csv(folder / "runs.csv"))
            row["ratio_cpu"] = row["reduce_cpu"] / row["bare_cpu"]
            row["ratio_before"] = row["before"] / row["bare"]
            row["ratio_before_cpu"] = row["before_cpu"] / row["bare_cpu"]
            p = args.workdir / "processed"
            a, b = (pd.read_parquet(p / f"{fmt}-{procs}-{m}" / "paper-sample" / "points.parquet") for m in ("reduce", "before"))
            pd.testing.assert_frame_equal(a, b, check_exact=True)  # the same points as the previous code, exactly
            results[f"{fmt}_{procs}proc"] = row
            print(f"{fmt}, {procs} process(es): bare {row['bare']:.2f} s, reduce {row['reduce']:.2f} s, "
                  f"ratio {row['ratio']:.2f} (CPU time {row['ratio_cpu']:.2f})", file=sys.stderr)
    print("| campaign | processes | bare read, wall (CPU) | reduce, wall (CPU) | reduce / bare, wall (CPU) |"
          " before / bare, wall (CPU) |")
    print("|---|---|---|---|---|---|")
    for key, row in results.items():
        fmt, procs = key.split("_")
        bare = "asammdf" if fmt == "mf4" else "pyarrow"
        print(f"| {fmt.upper()} ({bare}), {row['runs']} runs | {procs[0]} | {row['bare']:.2f} s ({row['bare_cpu']:.2f} s) | "
              f"{row['reduce']:.2f} s ({row['reduce_cpu']:.2f} s) | {row['ratio']:.2f} ({row['ratio_cpu']:.2f}) | "
              f"{row['ratio_before']:.2f} ({row['ratio_before_cpu']:.2f}) |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
