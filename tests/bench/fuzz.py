"""Benchmark: fuzz every command key of the topic table with N malformed or random payloads.

    .venv/bin/python tests/bench/fuzz.py [--n 10000] [--typed 200] [--seed 1] [--window 16]
                                         [--keep DIR]

Starts the small simulated stack of tests/deploy/fuzzstack.py (real processes, sim time),
sends N raw Zenoh queries per key (tests/deploy/fuzzgen.py categories) plus typed hostile
requests through the Bus, then makes the vehicle and arm safe and checks that every service is
still the same process, healthy, and that valid commands still work. Prints a table per key:
sent, rejected with a reason (and how many of those as invalid), accepted, timeouts, crashes
(service restarts + internal errors), other failures, rate; then the answers per payload
category. Target: zero timeouts, crashes and other failures.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.deploy.campaign import finish, run_campaign, table  # noqa: E402
from tests.deploy.fuzzstack import FuzzStack  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="raw payloads per command key")
    ap.add_argument("--typed", type=int, default=200, help="typed Bus requests per key")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--window", type=int, default=16, help="queries in flight")
    ap.add_argument("--keep", metavar="DIR", help="run in DIR and keep it (services' logs)")
    args = ap.parse_args()
    with contextlib.ExitStack() as scope:
        tmp = args.keep or scope.enter_context(tempfile.TemporaryDirectory(prefix="seapick-fuzz-"))
        Path(tmp).mkdir(parents=True, exist_ok=True)
        stack = FuzzStack(Path(tmp))
        t0 = time.monotonic()
        try:
            stack.start()
            print(f"stack up in {time.monotonic() - t0:.1f} s: {', '.join(stack.services)}")

            def progress(r) -> None:
                print(
                    f"  {r.key:30} {r.sent:6d} sent in {r.seconds:6.1f} s {dict(r.classes)}",
                    flush=True,
                )
                for reason, count in r.reasons.most_common(3):
                    print(f"      {count:6d} x {reason}", flush=True)

            camp = run_campaign(stack, args.n, args.seed, args.typed, args.window, progress)
            said = finish(stack, camp)
            valid = stack.check_valid_commands()
        finally:
            stack.stop()
    print()
    print(table(camp))
    print()
    cats: Counter[tuple[str, str]] = Counter()
    for r in camp.results:
        cats.update(r.by_category)
    names = sorted({c for c, _ in cats})
    classes = sorted({k for _, k in cats})
    print(f"{'category':18} " + " ".join(f"{k:>15}" for k in classes))
    for c in names:
        print(f"{c:18} " + " ".join(f"{cats[(c, k)]:15d}" for k in classes))
    print()
    foreign = sum(r.foreign_encoding_accepted for r in camp.results)
    print(f"valid payloads accepted under a foreign encoding: {foreign}")
    restarted = {k: v for k, v in camp.restarts_after.items() if v}
    changed = [k for k in camp.pids_before if camp.pids_before[k] != camp.pids_after.get(k)]
    grew = {
        k: camp.bus_errors_after.get(k, 0) - v
        for k, v in camp.bus_errors_before.items()
        if camp.bus_errors_after.get(k, 0) != v
    }
    print(
        f"restarts: {restarted or 'none'}; pids changed: {changed or 'none'}; "
        f"bus.errors grew: {grew or 'none'}"
    )
    print(f"make_safe: {said}")
    print(f"valid commands after: {valid}")
    failures = camp.failures()
    print(f"failures: {len(failures)}")
    for f in failures:
        print("  " + f)
    return 1 if failures or restarted or changed or grew else 0


if __name__ == "__main__":
    sys.exit(main())
