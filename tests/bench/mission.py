"""Benchmark: seeded simulated dives, the grasp success over them, and the speed achieved.

    .venv/bin/python tests/bench/mission.py [--dives 20] [--first-seed 1] [--speed 12] [--keep FILE]

Each dive is ``seapick dive --sim --json --seed N`` (the default mission and world: 7 animals on
a 10 x 10 m patch at 10 m depth in a 0.2 m/s current, both cameras). The per-dive table shows
what the mission reports (attempts: targets the arm tried; grasps: gripper closures with the
retries; placed) next to the simulated world's truth read back from the dive's MCAP log
(closures on an animal that held, animals really in the basket). The totals give:

- grasp success = placed / attempts over all dives (the acceptance: >= 95 %; the paper's field
  result: > 80 %), and the same with the world's basket count instead of the mission's;
- the success of single closures (picked / grasps: a failed grasp is retried);
- the speed factor achieved (sim time / wall time from sim/clock; target >= 10x), asked 12x by
  default so that what the machine keeps up with shows (the paced clock never runs faster than
  asked: at 10x it can only report <= 10).

Perception's precision and recall on rendered frames (tests/perception/dataset.py) are printed
first.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def world_truth(log: str | None) -> dict[str, int]:
    """Grasps and basket drops the simulated world decided, from the dive's MCAP."""
    out = {"closures": 0, "held": 0, "in_basket": 0}
    if not log:
        return out
    path = Path(log) if Path(log).is_absolute() else REPO / log
    if not path.exists():
        return out
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader  # reads a log whose end was cut off, too

    with path.open("rb") as f:
        try:
            for _schema, channel, message in NonSeekingReader(f).iter_messages():
                if not channel.topic.endswith("/sim/world/event"):
                    continue
                e = json.loads(message.data)
                if e["kind"] == "grasp":
                    out["closures"] += 1
                    out["held"] += bool(e["success"])
                elif e["kind"] == "basket":
                    out["in_basket"] += 1
        except McapError:  # the last chunk of a log cut off at the stop
            pass
    return out


def perception_figures() -> str:
    from services.perception.detector import ColourDetector
    from tests.perception.dataset import frames, score

    s = score(ColourDetector(), frames(96, seed=101))
    return (
        f"perception (colour detector, 96 rendered frames): precision {s.precision:.3f}, "
        f"recall {s.recall:.3f} (TP {s.true_pos}, FP {s.false_pos}, FN {s.false_neg})"
    )


def dive(seed: int, speed: float, timeout_s: float, wrapper: tuple[str, ...] = ()) -> dict:
    """One default dive (``wrapper``: a command it runs under, e.g. under-load), in a folder of
    its own: the dive log goes to its ``logs/`` (dives side by side never share one, where a
    second logger refuses to write) and each component's output to ``components/``."""
    work = Path(tempfile.mkdtemp(prefix=f"seapick-bench-{seed}-"))
    logs = str(work / "components")
    started = time.monotonic()
    r = subprocess.run(
        [
            *wrapper,
            sys.executable,
            "-m",
            "shared.cli",
            "dive",
            "--sim",
            "--json",
            "--seed",
            str(seed),
            "--speed",
            str(speed),
            "--timeout",
            str(timeout_s),
            "--log-dir",
            logs,
        ],
        cwd=work,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        capture_output=True,
        text=True,
    )
    wall = time.monotonic() - started
    try:
        s = json.loads(r.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        s = {"outcome": "no summary", "reason": r.stderr.strip()[-200:]}
    s["seed"], s["bench_wall_s"], s["exit"] = seed, wall, r.returncode
    s["truth"] = world_truth(s.get("log"))
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dives", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--speed", type=float, default=12.0)
    ap.add_argument("--timeout", type=float, default=600.0, help="wall seconds per dive")
    ap.add_argument("--no-perception", action="store_true", help="skip the perception figures")
    ap.add_argument("--keep", help="write every dive's summary (JSON lines) to this file")
    args = ap.parse_args()
    if not args.no_perception:
        print(perception_figures(), flush=True)
    head = (
        f"{'seed':>4} {'outcome':>10} {'seen':>4} {'tried':>5} {'grasps':>6} {'picked':>6} "
        f"{'placed':>6} | {'held':>4} {'basket':>6} | {'success':>7} {'dive s':>7} {'speed':>6} "
        f"{'wall s':>6}"
    )
    print(head)
    print("-" * len(head))
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.dives):
        s = dive(seed, args.speed, args.timeout)
        rows.append(s)
        if args.keep:
            with open(args.keep, "a") as f:
                f.write(json.dumps(s) + "\n")
        t = s["truth"]
        ok = s.get("outcome") == "completed"
        print(
            f"{seed:>4} {s.get('outcome', '?')[:10]:>10} {s.get('seen', 0):>4} "
            f"{s.get('attempts', 0):>5} {s.get('grasps', 0):>6} {s.get('picked', 0):>6} "
            f"{s.get('placed', 0):>6} | {t['held']:>4} {t['in_basket']:>6} | "
            f"{100 * s.get('success_rate', 0):>6.0f}% {s.get('dive_time_s', 0):>7.0f} "
            f"{s.get('speed_factor', 0):>5.1f}x {s['bench_wall_s']:>6.0f}"
            + ("" if ok else f"  ({s.get('reason', '')[:60]})"),
            flush=True,
        )
    attempts = sum(r.get("attempts", 0) for r in rows)
    placed = sum(r.get("placed", 0) for r in rows)
    grasps = sum(r.get("grasps", 0) for r in rows)
    picked = sum(r.get("picked", 0) for r in rows)
    basket = sum(r["truth"]["in_basket"] for r in rows)
    completed = sum(r.get("outcome") == "completed" for r in rows)
    speeds = [r["speed_factor"] for r in rows if r.get("speed_factor")]
    print("-" * len(head))
    print(f"dives completed: {completed}/{len(rows)}")
    if attempts:
        print(
            f"grasp success (placed / attempts): {placed}/{attempts} = {100 * placed / attempts:.1f} % "
            f"(target >= 95 %; the paper's field result > 80 %)"
        )
        print(
            f"  with the world's basket count:   {basket}/{attempts} = {100 * basket / attempts:.1f} %"
        )
    if grasps:
        print(
            f"single closures that held (picked / grasps): {picked}/{grasps} = "
            f"{100 * picked / grasps:.1f} % (a failed grasp is retried)"
        )
    if speeds:
        print(
            f"speed factor achieved: median {statistics.median(speeds):.1f}x, min {min(speeds):.1f}x "
            f"= {statistics.median(speeds) / args.speed:.2f} of the {args.speed:g}x asked "
            f"(target >= 10x with both cameras)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
