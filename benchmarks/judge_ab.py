"""Benchmark: the campaign-level checks of `reduce` (``benchkit.reduce.judge.judge``), this tree
against the previous code, in one process, with a check that both give the same result.

Usage: python benchmarks/judge_ab.py FOLDER [--previous main] [--repeat 7]

The runs of the campaign FOLDER are read once (``read_runs``, one process); then both versions
(the previous one loaded by benchmarks/previous.py as ``bk_prev``) judge a fresh copy of them,
alternating (new first, then old first), ``--repeat`` times each, after one warm-up call. CPU
time of this process (``time.process_time``), median and all: on a shared machine the steadiest
comparison of the two versions. The points, the judged runs, the failures and the warnings of the
two are compared exactly (``equal: True``).
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--previous", default="main")
    ap.add_argument("--repeat", type=int, default=7)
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
    cpu: dict[str, list[float]] = {"new": [], "previous": []}
    for i in range(args.repeat):
        for name in list(sides)[:: 1 if i % 2 == 0 else -1]:
            j, c = sides[name]
            r = runs.copy()
            c0 = time.process_time()
            j.judge(c, r, k)
            cpu[name].append(time.process_time() - c0)
    for name, v in cpu.items():
        print(f"{name}: median CPU {statistics.median(v):.3f} s (all: {' '.join(f'{x:.3f}' for x in v)})")


if __name__ == "__main__":
    main()
