"""The fuzzer (tests/fuzzer.py) over many cases, in worker processes: the outcome table and every
defect (a traceback, a NaN or Inf in an image, a hang, a process over 2 GiB).

    python bench/fuzz.py [--cases 10000] [--seed 0] [--workers N] [--timeout 60] [--json PATH]

Each worker renders its cases in its own folder, one after another in one process (kernels are
compiled once per worker), and is replaced after 500 cases. Exits non-zero on any defect.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time

from _common import ROOT, Table

sys.path.insert(0, os.path.join(ROOT, "tests"))
import fuzzer  # noqa: E402

_DIR = None


def _init():
    global _DIR
    _DIR = tempfile.mkdtemp(prefix="fogvol-fuzz-")
    fuzzer.prepare_assets(_DIR)


def _one(args):
    seed, timeout = args
    try:
        outcome, detail = fuzzer.run_case(fuzzer.make_case(seed), _DIR, timeout)
    except BaseException as exc:  # noqa: BLE001 (the fuzzer's own failure: reported, not a hung pool)
        outcome, detail = "traceback", f"fuzzer: {type(exc).__name__}: {exc}"[:400]
    return seed, outcome, detail


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0, help="the first case's seed (cases are seed .. seed + cases - 1)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--timeout", type=int, default=60, help="seconds a case may take")
    ap.add_argument("--json", help="write the counts and defects here")
    args = ap.parse_args()
    counts = {k: 0 for k in fuzzer.OUTCOMES}
    defects = []
    t0 = time.perf_counter()
    tab = Table(["cases", "seconds"] + list(fuzzer.OUTCOMES), title=f"fuzzing {args.cases} cases from seed {args.seed} "
                f"on {args.workers} workers", widths=[8, 8, 7, 7, 9, 9, 6, 6])
    step = max(args.cases // 20, 1)
    with mp.get_context("spawn").Pool(args.workers, initializer=_init, maxtasksperchild=500) as pool:
        todo = [(s, args.timeout) for s in range(args.seed, args.seed + args.cases)]
        for k, (seed, outcome, detail) in enumerate(pool.imap_unordered(_one, todo, chunksize=4), 1):
            counts[outcome] += 1
            if outcome not in ("error", "ok"):
                defects.append(dict(seed=seed, outcome=outcome, detail=detail))
                print(f"  seed {seed}: {outcome}: {detail.splitlines()[0][:200]}", flush=True)
            if k % step == 0 or k == args.cases:
                tab.row(k, f"{time.perf_counter() - t0:.0f}", *(counts[o] for o in fuzzer.OUTCOMES))
    seconds = time.perf_counter() - t0
    print(f"{args.cases} cases in {seconds:.0f} s: " + ", ".join(f"{counts[o]} {o}" for o in fuzzer.OUTCOMES))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(cases=args.cases, seed=args.seed, seconds=seconds, counts=counts, defects=defects), fh,
                      indent=1)
    sys.exit(1 if defects else 0)


if __name__ == "__main__":
    main()
