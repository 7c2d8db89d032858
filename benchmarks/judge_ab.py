"""Benchmark: the campaign-level checks of `reduce` (``benchkit.reduce.judge.judge``), this tree
against the previous code, in one process, with a check that both give the same result.

Usage: python benchmarks/judge_ab.py FOLDER [--previous main] [--repeat 7] [--parts]

The runs of the campaign FOLDER are read once (``read_runs``, one process); then both versions
(the previous one loaded by benchmarks/previous.py as ``bk_prev``) judge a fresh copy of them,
alternating (new first, then old first), ``--repeat`` times each, after one warm-up call. CPU
time of this process (``time.process_time``), median and all: on a shared machine the steadiest
comparison of the two versions. The points, the judged runs, the failures and the warnings of the
two are compared exactly (``equal: True``). ``--parts``: also the CPU time of each step that
``judge`` calls (the functions of its module, timed around each call; medians over the calls).
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
import time
from pathlib import Path

import pandas as pd


def _same(a, b) -> bool:
    """Whether two Reductions hold the same tables (exactly) and the same messages."""
    try:
        for x, y in ((a.runs, b.runs), (a.cvt_all, b.cvt_all), (a.points, b.points)):
            pd.testing.assert_frame_equal(x, y, check_exact=True)
    except AssertionError:
        return False
    return (a.failures, a.warnings, a.inp.to_dict(), a.out.to_dict()) == (
        b.failures,
        b.warnings,
        b.inp.to_dict(),
        b.out.to_dict(),
    )


#: the steps of ``judge`` timed with ``--parts`` (names in its module; one that a version lacks is left out)
PARTS = ("setpoint_problems", "equipment_checks.run_problems", "equipment_checks.campaign_problems", "_equipment",
         "cvt_run_losses", "cvt_problems", "campaign_failures", "_outlier_reasons", "exclude", "_used", "point_table",
         "surface_check", "_flag_points")  # fmt: skip


def _timed(judge_module, spent: dict[str, float]) -> None:
    """Wrap the :data:`PARTS` of ``judge_module`` so that their CPU time adds up in ``spent``."""
    for name in PARTS:
        owner, attr = judge_module, name
        if "." in name:
            owner, attr = getattr(judge_module, name.split(".")[0]), name.split(".")[1]
        f = getattr(owner, attr, None)
        if f is None:
            continue

        def timed(*a, _f=f, _name=name, **kw):
            c0 = time.process_time()
            try:
                return _f(*a, **kw)
            finally:
                spent[_name] += time.process_time() - c0

        setattr(owner, attr, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--previous", default="main")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--parts", action="store_true")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from previous import load_previous, module

    import benchkit.reduce.campaign as new_campaign
    import benchkit.reduce.judge as new_judge
    import benchkit.reduce.reading as new_reading

    load_previous(args.previous)
    old_reading, old_judge = module("bk_prev", "reduce.reading"), module("bk_prev", "reduce.judge")
    k = new_campaign.ReduceSettings().outlier_k
    sides = {
        "new": (new_judge, new_reading.open_campaign(args.folder)),
        "previous": (old_judge, old_reading.open_campaign(args.folder)),
    }
    runs, _ = new_reading.read_runs(sides["new"][1], new_campaign.ReduceSettings().steady, 1, False)
    result = {name: j.judge(c, runs.copy(), k) for name, (j, c) in sides.items()}  # warm-up and check
    print(f"equal: {_same(result['new'], result['previous'])}")
    spent = {name: collections.defaultdict(float) for name in sides}
    if args.parts:
        for name, (j, _) in sides.items():
            _timed(j, spent[name])
    cpu: dict[str, list[float]] = {"new": [], "previous": []}
    parts: dict[str, dict[str, list[float]]] = {name: collections.defaultdict(list) for name in sides}
    for i in range(args.repeat):
        for name in list(sides)[:: 1 if i % 2 == 0 else -1]:
            j, c = sides[name]
            r = runs.copy()
            spent[name].clear()
            c0 = time.process_time()
            j.judge(c, r, k)
            cpu[name].append(time.process_time() - c0)
            for part, t in spent[name].items():
                parts[name][part].append(t)
    for name, v in cpu.items():
        print(f"{name}: median CPU {statistics.median(v):.3f} s (all: {' '.join(f'{x:.3f}' for x in v)})")
    for part in sorted(parts["previous"], key=lambda p: -statistics.median(parts["previous"][p])):
        new, old = (statistics.median(parts[n][part]) if parts[n][part] else float("nan") for n in sides)
        print(f"  {part:36s} new {1e3 * new:6.1f} ms   previous {1e3 * old:6.1f} ms")


if __name__ == "__main__":
    main()
