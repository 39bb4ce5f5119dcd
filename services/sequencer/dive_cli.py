"""``seapick dive --sim``: the project's main job — a whole simulated dive.

It launches the stack of ``deploy/sim.toml`` (each component its own process, the same launcher
as ``seapick launch``), runs it, stops it and prints a summary (``--json``: one JSON object).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time

from shared.config import ConfigError
from shared.runtime import launchfile
from shared.runtime.launcher import Launcher


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim", action="store_true", help="dive in the simulator (the only kind here yet)")
    parser.add_argument("--launch", default="deploy/sim.toml", help="launch file of the stack")
    parser.add_argument("--speed", type=float, default=10.0, help="sim clock speed (x real time)")
    parser.add_argument("--duration", type=float, default=20.0, help="wall seconds to run")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.sim:
        print("seapick dive: only --sim is available (a real dive: seapick launch deploy/vehicle.toml)", file=sys.stderr)
        return 2
    try:
        spec = launchfile.load(args.launch, {"speed": args.speed})
    except ConfigError as exc:
        print(f"seapick dive: {exc}", file=sys.stderr)
        return 2
    launcher = Launcher(spec, log_dir=tempfile.mkdtemp(prefix="seapick-dive-"))
    launcher.open_network()
    started = time.monotonic()
    launcher.start()
    try:
        while time.monotonic() - started < args.duration:
            launcher.poll()
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        launcher.stop()
    elapsed = time.monotonic() - started
    summary = {
        "launch": args.launch,
        "wall_time_s": round(elapsed, 2),
        "speed_factor": spec.launch.speed,
        "components": {c.entry.instance: {"restarts": c.restarts, "exit": c.last_exit} for c in launcher.children},
        "logs": launcher.log_dir,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"seapick dive: ran {args.launch} for {elapsed:.1f} s at {spec.launch.speed:g}x")
        for name, c in summary["components"].items():
            print(f"  {name:20s} restarts {c['restarts']}  exit {c['exit']}")
        print(f"  component logs: {launcher.log_dir}")
    return 0
