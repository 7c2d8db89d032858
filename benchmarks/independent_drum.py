"""benchkit's baseline forecast against the independent virtual drum (no hidden effect), 3 seeds.

Writes and reduces the virtual bench campaign and builds its maps (``benchkit sample``,
``benchkit reduce``, ``benchkit maps build``) in a temporary folder, writes a clean drum folder
(``benchkit.virtual.drum``, which shares no code with benchkit's model) per seed, runs
``benchkit diagnose <folder> --json`` on each and prints, per condition, the drum's measured
fuel, benchkit's baseline forecast and the error, with the diagnosis' cause. The table goes to
``benchmarks/results/independent_drum.json``. About 1.5 min on 2 cores.

Usage: python benchmarks/independent_drum.py [--seeds 1 2 3] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from typer.testing import CliRunner

from benchkit import __version__
from benchkit.cli import app
from benchkit.io.atomic import atomic_write_json
from benchkit.virtual.drum import PAPER_CONDITIONS, DrumConfig, write_drum_folder


def _cli(*args: str) -> str:
    r = CliRunner().invoke(app, list(args))
    if r.exit_code != 0:
        raise SystemExit(f"benchkit {' '.join(args)} failed ({r.exit_code}):\n{r.output}")
    return r.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "independent_drum.json"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="independent-drum-"))
    try:
        raw, processed = tmp / "raw", tmp / "processed"
        _cli("sample", "--out", str(raw))
        _cli("reduce", str(raw), "--out", str(processed), "--workers", "1")
        _cli("maps", "build", str(processed), "--raw", str(raw))
        runs = []
        for seed in args.seeds:
            folder = tmp / f"drum-seed{seed}"
            truth = write_drum_folder(DrumConfig(seed=seed), folder)["truth"]
            dg = json.loads(_cli("diagnose", str(folder), "--processed", str(processed), "--out", str(tmp / f"dg{seed}"),
                                 "--json"))
            true_by_file = {t["file"]: t["l_per_100km"] for t in truth}
            rows = [{"condition": c["condition"], "mode": c["mode"], "measured_l_per_100km": c["measured_l_per_100km"],
                     "true_l_per_100km": true_by_file[c["file"]], "forecast_l_per_100km": c["forecast_l_per_100km"],
                     "error_pct": 100.0 * (c["forecast_l_per_100km"] - c["measured_l_per_100km"]) / c["measured_l_per_100km"],
                     "held_out": c["held_out"]} for c in dg["conditions"]]
            runs.append({"seed": seed, "cause": dg["cause"], "causes_ranked": dg["causes_ranked"],
                         "baseline_max_abs_error_pct": dg["baseline_max_abs_error_pct"],
                         "extended_max_abs_error_pct": dg["extended_max_abs_error_pct"], "conditions": rows})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    table = []
    for cond, mode in PAPER_CONDITIONS:
        cells = [next(r for r in run["conditions"] if (r["condition"], r["mode"]) == (cond, mode)) for run in runs]
        table.append({"condition": cond, "mode": mode,
                      "measured_l_per_100km": statistics.mean(c["measured_l_per_100km"] for c in cells),
                      "forecast_l_per_100km": statistics.mean(c["forecast_l_per_100km"] for c in cells),
                      "error_pct_per_seed": [round(c["error_pct"], 2) for c in cells],
                      "max_abs_error_pct": max(abs(c["error_pct"]) for c in cells)})
    print(f"benchkit {__version__} baseline vs the independent virtual drum, no hidden effect, seeds {args.seeds}")
    print(f"{'condition':<10} {'mode':<7} {'measured':>9} {'forecast':>9}  error per seed [%]")
    for t in table:
        print(f"{t['condition']:<10} {t['mode']:<7} {t['measured_l_per_100km']:>9.3f} {t['forecast_l_per_100km']:>9.3f}  "
              + "  ".join(f"{e:+6.2f}" for e in t["error_pct_per_seed"]))
    for run in runs:
        print(f"seed {run['seed']}: cause {run['cause']} (ranked {run['causes_ranked']}), held-out max |error| "
              f"baseline {run['baseline_max_abs_error_pct']:.2f} %, extended {run['extended_max_abs_error_pct']:.2f} %")
    elapsed = time.perf_counter() - t0
    print(f"{elapsed:.0f} s")
    result = {"benchkit_version": __version__, "command": "python benchmarks/independent_drum.py",
              "seeds": args.seeds, "table": table, "runs": runs, "elapsed_s": round(elapsed, 1)}
    atomic_write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
