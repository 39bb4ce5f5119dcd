"""``seapick teleop``: drive from this surface station (gamepad, or the keyboard in this
terminal) and serve the surface page; plus ``pads``, ``mapping`` and ``lease`` tools.

    seapick teleop [--station ID] [--input auto|sdl|keyboard|none] [--port 8088] ...
    seapick teleop pads                    the joysticks SDL sees, and their mappings
    seapick teleop mapping [FILE]          the mapping in force (the default, or FILE over it)
    seapick teleop lease status|take|release [--station ID]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from typing import Any

from shared.bus import ZenohSettings
from shared.cliargs import from_param
from shared.config import ConfigError

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--station", help="this station's id (default: the host name)")
    parser.add_argument(
        "--input", choices=("auto", "sdl", "keyboard", "none"), help="input device (default auto)"
    )
    parser.add_argument(
        "--pad", help="use the pad whose name contains this (or with this SDL GUID)"
    )
    parser.add_argument("--mapping", help="TOML mapping file (see seapick teleop mapping)")
    parser.add_argument("--sdl-mappings", help="extra SDL mappings (gamecontrollerdb.txt)")
    parser.add_argument("--host", help="page address (default 127.0.0.1)")
    declared = _params().by_name
    parser.add_argument(
        "--port",
        type=from_param(declared["http_port"]),
        help="page port (default 8088; 0: any free port)",
    )
    parser.add_argument("--no-page", action="store_true", help="do not serve the surface page")
    parser.add_argument(
        "--camera", action="append", help="a camera to show (repeat; default side, top)"
    )
    parser.add_argument(
        "--no-auto-acquire", action="store_true", help="do not take a vacant lease at start"
    )
    parser.add_argument(
        "--gain", type=from_param(declared["gain"]), help="starting gain 0.1..1 (default 0.5)"
    )
    _network(parser)
    parser.set_defaults(func=run)
    sub = parser.add_subparsers(dest="teleop_command", metavar="TOOL")
    pads = sub.add_parser("pads", help="list the joysticks SDL sees and whether it maps them")
    pads.add_argument("--json", action="store_true")
    pads.add_argument("--sdl-mappings", help="extra SDL mappings (gamecontrollerdb.txt)")
    pads.set_defaults(func=run_pads)
    mapping = sub.add_parser("mapping", help="print the mapping in force (checks a mapping file)")
    mapping.add_argument("file", nargs="?", help="a TOML mapping file")
    mapping.set_defaults(func=run_mapping)
    lease = sub.add_parser(
        "lease", help="who holds the control lease; ask a station to take or release it"
    )
    lease.add_argument("action", choices=("status", "take", "release"))
    lease.add_argument("--station", help="the station to ask (take: the one that takes control)")
    lease.add_argument("--json", action="store_true")
    _network(lease)
    lease.set_defaults(func=run_lease)


def _params():
    from services.teleop import PARAMS

    return PARAMS


def _network(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="rov1", help="vehicle id (default rov1)")
    p.add_argument(
        "--connect",
        action="append",
        help=f"Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or {DEFAULT_CONNECT})",
    )


def _settings(args: argparse.Namespace, mode: str) -> ZenohSettings:
    env = ZenohSettings.from_env()
    connect = tuple(args.connect or env.connect or (DEFAULT_CONNECT,))
    listen = env.listen if mode == "peer" else ()
    return ZenohSettings(mode=mode, connect=connect, listen=listen, config_file=env.config_file)


def run(args: argparse.Namespace) -> int:
    from services.teleop import COMPONENT
    from services.teleop.service import check_station, default_station
    from shared.runtime.service import Common, run_component

    section: dict[str, Any] = {}
    for key, value in (
        ("station", args.station),
        ("input", args.input),
        ("pad", args.pad),
        ("mapping_file", args.mapping),
        ("sdl_mappings_file", args.sdl_mappings),
        ("http_host", args.host),
        ("http_port", args.port),
        ("cameras", args.camera),
        ("gain", args.gain),
    ):
        if value is not None:
            section[key] = value
    if args.no_page:
        section["page"] = False
    if args.no_auto_acquire:
        section["auto_acquire"] = False
    try:
        config = COMPONENT.params.load(section, "options")
        if config.mapping_file:
            from services.teleop.mapping import load_mapping

            load_mapping(config.mapping_file)  # refuse a bad file before anything starts
        station = check_station(config.station or default_station())
    except (ConfigError, ValueError) as exc:
        print(f"seapick teleop: {exc}", file=sys.stderr)
        return 2
    config["station"] = station
    common = Common(vehicle=args.vehicle, zenoh=_settings(args, "peer"))
    return run_component(COMPONENT, f"teleop-{station}", config, common)


def run_pads(args: argparse.Namespace) -> int:
    from services.teleop.sdl_input import SdlInput, SdlUnavailable, list_pads

    try:
        if args.sdl_mappings:
            SdlInput(mappings_file=args.sdl_mappings)
        pads = list_pads()
    except SdlUnavailable as exc:
        print(f"seapick teleop pads: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(pads))
        return 0
    if not pads:
        print("no joystick found (is it plugged in, and readable in /dev/input?)")
    for p in pads:
        kind = (
            "game controller"
            if p["game_controller"]
            else "raw joystick (use axisN/buttonN in a mapping file)"
        )
        print(f"{p['index']}: {p['name']}  guid {p['guid']}  {kind}")
    return 0


def run_mapping(args: argparse.Namespace) -> int:
    from services.teleop.mapping import describe, load_mapping

    try:
        mapping = load_mapping(args.file)
    except ConfigError as exc:
        print(f"seapick teleop mapping: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(describe(mapping))
    return 0


def run_lease(args: argparse.Namespace) -> int:
    from shared.bus import Bus, CommandFailed
    from shared.messages.teleop import LeaseRequest, LeaseState
    from shared.topics import topic

    try:
        bus = Bus.open(args.vehicle, f"teleop-cli-{os.getpid()}", _settings(args, "client"))
    except Exception as exc:
        print(f"seapick teleop lease: cannot reach Zenoh: {exc}", file=sys.stderr)
        return 2
    try:
        if args.action == "status":
            got: list[LeaseState] = []
            seen = threading.Event()

            def on_state(msg: LeaseState) -> None:
                got.append(msg)
                seen.set()

            bus.subscribe(topic("teleop/lease"), on_state)
            if not seen.wait(3.0):
                print("no lease state heard for 3 s: nobody holds the lease (or no station runs)")
                return 1
            s = got[-1]
            if args.json:
                print(
                    json.dumps(
                        {
                            "holder": s.holder,
                            "epoch": s.epoch,
                            "previous": s.previous,
                            "reason": s.reason,
                        }
                    )
                )
            else:
                since = (
                    time.strftime("%H:%M:%S", time.localtime(s.since_ns / 1e9))
                    if s.since_ns
                    else "?"
                )
                print(
                    f"holder: {s.holder or 'nobody'} (epoch {s.epoch}, since {since}; {s.reason})"
                )
            return 0
        if not args.station:
            print(f"seapick teleop lease {args.action}: --station is needed", file=sys.stderr)
            return 2
        req = LeaseRequest(
            action=args.action, requester="cli", reason=f"seapick teleop lease {args.action}"
        )
        try:
            reply = bus.request(
                topic("teleop/{station}/lease"), req, timeout=5.0, station=args.station
            )
        except CommandFailed as exc:
            print(f"seapick teleop lease {args.action}: {exc}", file=sys.stderr)
            return 1
        except ValueError as exc:  # a station id that is not a key segment
            print(f"seapick teleop lease: {exc}", file=sys.stderr)
            return 2
        print(f"holder: {reply.holder or 'nobody'} (epoch {reply.epoch}): {reply.detail}")
        return 0
    finally:
        bus.close()
