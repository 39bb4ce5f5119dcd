"""``seapick launch deploy/<file>.toml``: start, supervise and stop a stack."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from shared.cliargs import from_param, writable_dir
from shared.config import ConfigError
from shared.runtime import launchfile
from shared.runtime.launcher import Launcher


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="launch file, e.g. deploy/sim.toml")
    declared = launchfile.LAUNCH_PARAMS.by_name
    parser.add_argument(
        "--speed",
        type=launchfile.parse_speed,
        help="sim clock speed, or max (overrides [launch] speed; a ceiling in lockstep)",
    )
    parser.add_argument(
        "--duration",
        type=from_param(declared["duration_s"]),
        help="stop after this many wall seconds",
    )
    parser.add_argument("--vehicle", help="vehicle id (overrides [launch] vehicle)")
    parser.add_argument(
        "--log-dir", type=writable_dir, help="write each component's output to DIR/<name>.log"
    )
    parser.add_argument("--check", action="store_true", help="only check the file and exit")
    parser.add_argument("--no-table", action="store_true", help="no live status table")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        spec = launchfile.load(
            args.file, {"speed": args.speed, "duration_s": args.duration, "vehicle": args.vehicle}
        )
    except ConfigError as exc:
        print(f"seapick launch: {exc}", file=sys.stderr)
        return 2
    if args.check:
        for e in spec.entries:
            print(f"{e.instance:20s} {e.module}")
        print(f"{args.file}: ok ({len(spec.entries)} components)")
        return 0
    return supervise(Launcher(spec, args.log_dir), table=not args.no_table and sys.stdout.isatty())


def supervise(launcher: Launcher, table: bool = False) -> int:
    stop = {"now": False}

    def on_signal(signum: int, _frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    launcher.open_network()
    launcher.start()
    duration = launcher.spec.launch.duration_s
    deadline = time.monotonic() + duration if duration > 0 else None
    started = time.monotonic()
    live = None
    if table:
        from rich.live import Live

        live = Live(render_table(launcher), refresh_per_second=4, transient=False)
        live.start()
    try:
        while not stop["now"]:
            launcher.poll()
            if live is not None:
                live.update(render_table(launcher))
            if deadline is not None and time.monotonic() >= deadline:
                break
            if not launcher.spec.launch.restart and launcher.all_exited():
                break
            time.sleep(0.1)
    finally:
        launcher.stop()
        if live is not None:
            live.update(render_table(launcher))
            live.stop()
    print(summary(launcher, time.monotonic() - started))
    failed = [
        c
        for c in launcher.children
        if c.last_exit not in (None, 0) and not launcher.spec.launch.restart
    ]
    return 1 if failed else 0


def render_table(launcher: Launcher):
    from rich.table import Table

    t = Table(title=f"seapick {launcher.common.vehicle} — {launcher.spec.source}")
    for col in ("service", "pid", "state", "restarts", "uptime"):
        t.add_column(col)
    for c in launcher.children:
        t.add_row(
            c.entry.instance, str(c.pid or "-"), c.state, str(c.restarts), f"{c.uptime():.0f} s"
        )
    return t


def summary(launcher: Launcher, elapsed: float) -> str:
    lines = [
        f"seapick launch: {launcher.spec.source} ran {elapsed:.1f} s "
        f"(vehicle {launcher.common.vehicle}, speed {launcher.common.speed:g}x)"
    ]
    for c in launcher.children:
        lines.append(
            f"  {c.entry.instance:20s} restarts {c.restarts}  last exit {c.last_exit}  {c.state}"
        )
    return "\n".join(lines)
