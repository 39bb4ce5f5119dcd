"""``seapick mission``: check or run a mission file, and pause / resume / abort the running one.

seapick mission check missions/collect.py        # file:line: reason for each problem
seapick mission run missions/collect.py          # runs it against a live stack
seapick mission pause | resume | abort [--hold]  # the sequencer's surface commands
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys

from services.sequencer.settings import PARAMS
from shared.bus import Bus, CommandFailed, ZenohSettings
from shared.cliargs import from_param
from shared.topics import alive_key, topic

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
MAX_DEPTH = from_param(PARAMS.by_name["max_depth_m"])
MAX_DEPTH_HELP = f"depth limit ({PARAMS.by_name['max_depth_m'].minimum:g}..{PARAMS.by_name['max_depth_m'].maximum:g} m)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="mission_command", metavar="ACTION")
    check = sub.add_parser("check", help="validate a mission file (file, line, reason)")
    check.add_argument("file")
    check.add_argument("--max-depth", type=MAX_DEPTH, default=40.0, help=MAX_DEPTH_HELP)
    check.set_defaults(func=run_check)
    run = sub.add_parser("run", help="run a mission file against a live stack")
    run.add_argument("file")
    _network(run)
    run.add_argument("--max-depth", type=MAX_DEPTH, default=40.0, help=MAX_DEPTH_HELP)
    run.add_argument(
        "--ready-timeout",
        type=from_param(PARAMS.by_name["ready_timeout_s"]),
        default=30.0,
        help="wait for the stack (s)",
    )
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    run.set_defaults(func=run_run)
    for name, text in (
        ("pause", "pause the running mission (the vehicle holds station)"),
        ("resume", "resume a paused mission"),
        ("abort", "abort: the arm vents, the vehicle surfaces"),
    ):
        p = sub.add_parser(name, help=text)
        _network(p)
        if name == "abort":
            p.add_argument("--hold", action="store_true", help="hold depth instead of surfacing")
            p.add_argument("--reason", default="operator abort")
        p.set_defaults(func=run_command, action=name)
    parser.set_defaults(func=lambda _a: (parser.print_help(), 2)[1])


def _network(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="rov1", help="vehicle id")
    p.add_argument(
        "--connect",
        action="append",
        help=f"Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or {DEFAULT_CONNECT})",
    )


def _settings(args: argparse.Namespace) -> ZenohSettings:
    env = ZenohSettings.from_env()
    connect = tuple(args.connect or env.connect or (DEFAULT_CONNECT,))
    return ZenohSettings(connect=connect, config_file=env.config_file)


def run_check(args: argparse.Namespace) -> int:
    from services.sequencer.loader import check_mission
    from services.sequencer.plan import Limits

    issues = check_mission(args.file, Limits(max_depth_m=args.max_depth))
    for issue in issues:
        print(issue, file=sys.stderr)
    if issues:
        print(f"seapick mission check: {len(issues)} problem(s) in {args.file}", file=sys.stderr)
        return 1
    print(f"{args.file}: ok")
    return 0


def run_command(args: argparse.Namespace) -> int:
    from shared.messages import AbortRequest, Empty

    bus = Bus.open(args.vehicle, "seapick-mission", _settings(args))
    try:
        if args.action == "abort":
            req = AbortRequest(reason=args.reason, surface=not args.hold)
        else:
            req = Empty()
        reply = bus.request(topic(f"sequencer/cmd/{args.action}"), req, timeout=5.0)
        print(f"seapick mission {args.action}: {reply.detail or 'accepted'}")
        return 0
    except CommandFailed as exc:
        print(f"seapick mission {args.action}: {exc.reason}", file=sys.stderr)
        return 1
    finally:
        bus.close()


def run_run(args: argparse.Namespace) -> int:
    from services.sequencer.loader import MissionFileError, load_mission
    from services.sequencer.plan import Limits

    try:
        mission = load_mission(args.file, Limits(max_depth_m=args.max_depth))
    except MissionFileError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        return 2
    try:
        return asyncio.run(_run(args, mission))
    except KeyboardInterrupt:
        return 130


async def _run(args: argparse.Namespace, mission) -> int:
    from services.sequencer.api import detect_clock
    from services.sequencer.checks import MissionError
    from services.sequencer.host import EVENT, MissionHost
    from services.sequencer.settings import Settings

    loop = asyncio.get_running_loop()
    bus = Bus.open(args.vehicle, "sequencer", _settings(args), loop=loop)
    try:
        alive = [
            r
            for r in bus.session.liveliness().get(alive_key(args.vehicle, "sequencer"), timeout=1.0)
            if r.ok
        ]
        if alive:
            print(
                f"seapick mission run: a sequencer already runs on {args.vehicle}; "
                "stop it (or its launch) first",
                file=sys.stderr,
            )
            return 2
        bus.declare_alive()
        clock = await detect_clock(bus)
        settings = Settings.defaults(max_depth_m=args.max_depth)
        host = MissionHost(bus, clock, settings, mission.path)
        if not args.json:
            bus.subscribe(EVENT, lambda e: print(f"[{e.state}] {e.kind}: {e.detail}", flush=True))
        try:
            await host.rov.wait_ready(
                args.ready_timeout, settings.require_manipulator, settings.require_perception
            )
        except MissionError as exc:
            print(f"seapick mission run: {exc}", file=sys.stderr)
            return 2
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, host.request_stop, "operator", "interrupted", True)
        summary = await host.run(mission)
        with contextlib.suppress(Exception):
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
        from shared.messages import encode

        if args.json:
            print(encode(summary).decode())
        else:
            print(json.dumps(json.loads(encode(summary)), indent=2))
        return 0 if summary.outcome == "completed" else 1
    finally:
        bus.close()
