"""Benchmark: the per-run stages of `reduce`, this tree against the previous code, on one run, in one process.

Usage: python benchmarks/run_stages_ab.py FOLDER [--previous main] [--run 7]

For the ``--run``-th ``cvt`` run of the campaign FOLDER (any format), each stage of its summary
(``summarise_run``; the read and checks, ``run_from_bytes``; ``_checked``; ``_check_magnitudes``;
the steady window, ``_window_stats``, and in it ``settle_index`` and ``drift_test``) is timed by
``timeit`` for both versions (the previous one loaded by benchmarks/previous.py as ``bk_prev``),
alternating; the minimum over the repeats, in microseconds per call: on a shared machine the
steadiest figure of a short call. The two versions' summaries of the run must be equal.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import timeit
from pathlib import Path

import numpy as np


def _stages(pkg: str, folder: Path, nth: int) -> tuple[dict, tuple]:
    mod = {k: importlib.import_module(f"{pkg}.{k}") for k in ("reduce.runs", "reduce.steady", "io.run_log",
                                                               "reduce.reading", "reduce.campaign")}
    runs, steady, run_log = mod["reduce.runs"], mod["reduce.steady"], mod["io.run_log"]
    c = mod["reduce.reading"].open_campaign(folder)
    m, rule = c.meta, mod["reduce.campaign"].ReduceSettings().steady
    rows = c.index.rows
    f = [x for x, k in zip(rows["file"], rows["kind"]) if k == "cvt"][nth]
    job = runs.RunJob(str(c.folder), f, "cvt", m.sample_rate_hz, m.run_duration_s, m.oil_temp_setpoint_c,
                      m.oil_temp_tolerance_c, rule, c.source, c.limits, c.scales, str(c.folder.resolve()))
    p = c.folder / f
    data = p.read_bytes()
    rate, dur = m.sample_rate_hz, m.run_duration_s
    log = run_log.run_from_bytes(p, data, c.source, "cvt", rate, dur)
    x = np.ascontiguousarray(log.matrix[:, runs.STEADY_COLUMNS["cvt"]])
    w = x[steady.window_start(x, rule, rate):]
    return {
        "summarise_run": lambda: runs.summarise_run(job),
        "run_from_bytes": lambda: run_log.run_from_bytes(p, data, c.source, "cvt", rate, dur),
        "_checked": lambda: run_log._checked(p, log.matrix, [], "cvt", rate, dur),
        "_check_magnitudes": lambda: runs._check_magnitudes(p, log, "cvt", job.limits),
        "_window_stats": lambda: runs._window_stats(p, log, job),
        "settle_index": lambda: steady.settle_index(x, rule),
        "drift_test": lambda: steady.drift_test(w, rule.drift_alpha),
    }, runs.summarise_run(job)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--previous", default="main")
    ap.add_argument("--run", type=int, default=7)
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from previous import load_previous

    prev, prev_summary = _stages(load_previous(args.previous).__name__, args.folder, args.run)
    this, this_summary = _stages("benchkit", args.folder, args.run)
    assert repr(prev_summary) == repr(this_summary), (prev_summary, this_summary)
    print(f"| stage ({args.folder.name}, cvt run {args.run}) | {args.previous} [us] | this tree [us] | ratio |")
    print("|---|---|---|---|")
    for name in this:
        n = 100 if name in ("summarise_run", "run_from_bytes") else 2000
        best = {"prev": float("inf"), "this": float("inf")}
        for _ in range(3):  # alternating, so that a burst of load hits both
            for side, fn in (("prev", prev[name]), ("this", this[name])):
                best[side] = min(best[side], min(timeit.repeat(fn, number=n, repeat=3)) / n * 1e6)
        print(f"| {name} | {best['prev']:.1f} | {best['this']:.1f} | {best['this'] / best['prev']:.2f} |")


if __name__ == "__main__":
    main()
