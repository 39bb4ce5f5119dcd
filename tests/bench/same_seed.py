"""Benchmark: the same seed gives the same dive at any speed and under load ([sim-time]).

    .venv/bin/python tests/bench/same_seed.py [--seeds 1 2 3 4 5] [--speeds 3 10] [--no-load]

For each seed, the default dive (``seapick dive --sim --json --seed N``, lockstep) runs at each
speed and, where ../shared/tools/under-load exists and unless ``--no-load``, at the last speed
beside two busy loops, all of one seed side by side. The table shows each run's outcome, counts,
species and dive time, and whether they match the first run (the same-seed test's rule: equal
outcome and counts, dive time within 2 %), then the speed achieved.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.bench.mission import dive  # noqa: E402
from tests.mission.test_same_seed import SAME  # noqa: E402

UNDER_LOAD = REPO.parent / "shared" / "tools" / "under-load"


def same(a: dict, b: dict) -> bool:
    if any(a.get(k) != b.get(k) for k in SAME):
        return False
    return abs(a.get("dive_time_s", 0) - b.get("dive_time_s", 0)) <= 0.02 * b.get("dive_time_s", 0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--speeds", type=float, nargs="+", default=[3.0, 10.0])
    ap.add_argument("--no-load", action="store_true", help="no run beside busy loops")
    ap.add_argument("--timeout", type=float, default=1800.0, help="wall seconds per dive")
    args = ap.parse_args()
    runs = [(f"{s:g}x", s, ()) for s in args.speeds]
    if not args.no_load and UNDER_LOAD.exists():
        runs.append(
            (f"{args.speeds[-1]:g}x loaded", args.speeds[-1], (str(UNDER_LOAD), "-n", "2", "--"))
        )
    elif not args.no_load:
        print(f"(no run under load: {UNDER_LOAD} is not there)")
    head = (
        f"{'seed':>4} {'run':>11} {'outcome':>10} {'seen':>4} {'tried':>5} {'grasps':>6} "
        f"{'picked':>6} {'placed':>6} {'lost':>4} {'dive s':>7} {'speed':>6}  same"
    )
    print(head)
    print("-" * len(head))
    identical = 0
    for seed in args.seeds:
        with ThreadPoolExecutor(len(runs)) as pool:
            futures = [pool.submit(dive, seed, sp, args.timeout, wrap) for _, sp, wrap in runs]
            results = [f.result() for f in futures]
        first = results[0]
        all_same = True
        for (name, _, _), s in zip(runs, results, strict=True):
            ok = same(s, first)
            all_same &= ok
            print(
                f"{seed:>4} {name:>11} {s.get('outcome', '?')[:10]:>10} {s.get('seen', 0):>4} "
                f"{s.get('attempts', 0):>5} {s.get('grasps', 0):>6} {s.get('picked', 0):>6} "
                f"{s.get('placed', 0):>6} {s.get('lost', 0):>4} {s.get('dive_time_s', 0):>7.1f} "
                f"{s.get('speed_factor', 0):>5.1f}x  {'yes' if ok else 'NO'}",
                flush=True,
            )
        identical += all_same
    print("-" * len(head))
    print(f"seeds with identical dives across runs: {identical}/{len(args.seeds)}")
    return 0 if identical == len(args.seeds) else 1


if __name__ == "__main__":
    sys.exit(main())
