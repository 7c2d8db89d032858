"""Robustness check of `benchkit diagnose` beyond the test suite (needs `make pipeline` first).

Hides each effect at two sizes the tests do not use, with two seeds each, plus clean folders and
five pairs of effects, diagnoses every folder against the sample map and prints one line per
folder: the hidden effects, the causes named (largest first) and the held-out max |error| before
and after the extensions. Exits 1 if any folder is named wrong. About 6 min on 2 cores.

Usage: python benchmarks/diagnose_robustness.py [--processed processed] [--workers 2] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchkit.diagnose.run import diagnose
from benchkit.maps.artefact import find_artefact
from benchkit.maps.lookup import MapLookup
from benchkit.virtual.drum import DrumConfig, DrumEffects, write_drum_folder

SIZES = {"engine_map": (0.03, 0.06), "road_load": (0.05, 0.08), "ratio_tracking": (0.08, 0.15),
         "oil_temperature": (6.0, 10.0), "speed_interpolation": (30.0, 50.0)}
#: pairs; the first named is the larger effect in fuel on the training tests
PAIRS = ({"engine_map": 0.07, "road_load": 0.04}, {"road_load": 0.08, "speed_interpolation": 20.0},
         {"oil_temperature": 10.0, "engine_map": 0.02}, {"ratio_tracking": 0.15, "road_load": 0.03},
         {"speed_interpolation": 50.0, "engine_map": 0.02})


def cases() -> list[tuple[dict, int]]:
    out, seed = [], 100
    for effect, sizes in SIZES.items():
        for size in sizes:
            for _ in range(2):
                seed += 1
                out.append(({effect: size}, seed))
    for _ in range(4):
        seed += 1
        out.append(({}, seed))
    for pair in PAIRS:
        seed += 1
        out.append((pair, seed))
    return out


def one(arg: tuple[dict, int, str, str]) -> dict:
    effects, seed, processed, tmp = arg
    folder = Path(tmp) / f"drum-{seed}"
    write_drum_folder(DrumConfig(effects=DrumEffects(**effects), seed=seed), folder)
    art = find_artefact(processed, "paper-sample")
    dg = diagnose(folder, MapLookup(art.maps, "piecewise").torque_loss_nm,
                  MapLookup(art.maps, "interpolated").torque_loss_nm)
    ok = sorted(dg.causes_ranked) == sorted(effects) if effects else dg.cause == "none"
    return {"effects": effects, "seed": seed, "named": dg.causes_ranked, "ok": ok,
            "baseline_max_abs_error_pct": round(dg.baseline_max_abs_error_pct, 2),
            "extended_max_abs_error_pct": round(dg.extended_max_abs_error_pct, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--processed", default="processed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    try:
        with ProcessPoolExecutor(args.workers) as ex:
            rows = list(ex.map(one, [(e, s, args.processed, tmp) for e, s in cases()]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for r in rows:
        print(f"{'ok ' if r['ok'] else 'BAD'} seed {r['seed']}: hidden {r['effects'] or 'none'} -> named "
              f"{r['named'] or 'none'}; held-out max |error| {r['baseline_max_abs_error_pct']:.2f} -> "
              f"{r['extended_max_abs_error_pct']:.2f} %")
    bad = [r for r in rows if not r["ok"]]
    print(f"{len(rows) - len(bad)} of {len(rows)} folders named as hidden")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
