"""``seapick status``: live services (liveliness), their health, and the rate of each topic."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import Counter

import zenoh

from shared.bus import ZenohSettings
from shared.cliargs import finite_in
from shared.messages import DecodeError, Health, decode


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        action="append",
        help="Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or tcp/127.0.0.1:7447)",
    )
    parser.add_argument("--vehicle", default="*", help="vehicle id (default: every vehicle)")
    parser.add_argument(
        "--window",
        type=finite_in(0.0, 60.0, "s", lo_open=True),
        default=2.0,
        help="seconds to measure topic rates (up to 60)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def collect(session: zenoh.Session, vehicle: str, window_s: float) -> dict:
    counts: Counter[str] = Counter()
    health: dict[str, dict] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with lock:
            counts[key] += 1
        if key.endswith("/health"):
            try:
                h = decode(sample.payload.to_bytes(), Health)
            except DecodeError:
                return
            with lock:
                health[key.split("/")[1] + "/" + h.service] = {
                    "state": h.state,
                    "pid": h.pid,
                    "uptime_s": round(h.uptime_s, 1),
                    "last_error": h.last_error,
                    "counters": h.counters,
                    "figures": h.figures,
                }

    sub = session.declare_subscriber(f"seapick/{vehicle}/**", on_sample)
    alive = sorted(
        {
            str(r.ok.key_expr)
            for r in session.liveliness().get(f"seapick/{vehicle}/@alive/*", timeout=2.0)
            if r.ok
        }
    )
    time.sleep(window_s)
    sub.undeclare()
    services = {}
    for key in alive:
        _, veh, _, name = key.split("/", 3)
        services[f"{veh}/{name}"] = {"alive": True, **health.get(f"{veh}/{name}", {})}
    for name, h in health.items():
        services.setdefault(name, {"alive": False, **h})
    rates = {k: round(n / window_s, 2) for k, n in sorted(counts.items())}
    return {"services": services, "topics": rates}


def run(args: argparse.Namespace) -> int:
    settings = ZenohSettings.from_env(mode="client")
    connect = tuple(args.connect or settings.connect or ("tcp/127.0.0.1:7447",))
    settings = ZenohSettings(
        mode="client", connect=connect, listen=(), config_file=settings.config_file
    )
    try:
        session = zenoh.open(settings.to_config())
    except zenoh.ZError as exc:
        print(f"seapick status: cannot reach Zenoh at {', '.join(connect)}: {exc}", file=sys.stderr)
        return 2
    try:
        report = collect(session, args.vehicle, args.window)
    finally:
        session.close()
    if args.json:
        print(json.dumps(report))
        return 0
    from rich.console import Console
    from rich.table import Table

    console = Console()
    t = Table(title="services")
    for col in ("service", "alive", "state", "pid", "uptime", "restarts", "last error"):
        t.add_column(col)
    restarts: dict[str, int] = {}
    for name, s in report["services"].items():
        if name.endswith("/launcher"):
            veh = name.split("/")[0]
            for k, v in s.get("counters", {}).items():
                if k.startswith("restarts."):
                    restarts[f"{veh}/{k[9:]}"] = v
    for name, s in report["services"].items():
        t.add_row(
            name,
            "yes" if s["alive"] else "no",
            s.get("state", "?"),
            str(s.get("pid", "")),
            f"{s.get('uptime_s', 0):.0f} s",
            str(restarts.get(name, "")),
            s.get("last_error", ""),
        )
    console.print(t)
    r = Table(title=f"topics (rate over {args.window:g} s)")
    r.add_column("key")
    r.add_column("Hz", justify="right")
    for k, v in report["topics"].items():
        r.add_row(k, f"{v:.1f}")
    console.print(r)
    if not report["services"]:
        print(f"no seapick service is live at {', '.join(connect)}", file=sys.stderr)
    return 0
