"""``seapick sim vehicle``: run the simulated ROV and its ArduSub alone, with its own clock.

No Zenoh and no launch file: any MAVLink client (MAVProxy, QGroundControl, the vehicle
service, pymavlink) can fly it, e.g.

    seapick sim vehicle --mavlink tcpin:127.0.0.1:5760 --speed 5 --seabed 10 --current 0.3
    mavproxy.py --master=tcp:127.0.0.1:5760

With ``--json-backend`` it is no autopilot but the physics of the real one: ArduSub SITL's JSON
physics backend on udp 127.0.0.1:9002+10N (``--instance N``), in SITL's lockstep:

    seapick sim vehicle --json-backend --instance 5 --seabed 10 --current 0.3
    MODEL=JSON INSTANCE=5 ../shared/ardusub/run      # MAVLink on tcp 127.0.0.1:5810
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import signal
import sys
import time
import tomllib
from collections.abc import Callable
from typing import Any

from shared.cliargs import finite_in, from_param
from shared.config import ConfigError
from sim.world.params import WORLD_PARAMS

STATUS_EVERY_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--mavlink",
        default="tcpin:127.0.0.1:5760",
        help="MAVLink endpoint (default %(default)s, like ArduSub SITL): tcpin:, tcp:, udpin:, udpout:",
    )
    parser.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file (`seapick keys mavlink --out FILE`): unsigned or "
        "wrongly signed messages are ignored, as by ArduSub after SETUP_SIGNING",
    )
    parser.add_argument(
        "--speed",
        type=finite_in(0.0, 1000.0, "x", lo_open=True),
        default=1.0,
        help="real-time factor (0..1000; default %(default)s)",
    )
    world = WORLD_PARAMS.by_name
    parser.add_argument(
        "--seabed",
        type=from_param(world["depth_m"]),
        metavar="M",
        help="seabed depth in m (default 10)",
    )
    parser.add_argument(
        "--current",
        type=from_param(world["current_mps"]),
        metavar="M_PER_S",
        help="mean water current in m/s (default 0.3)",
    )
    parser.add_argument(
        "--current-heading",
        type=from_param(world["current_heading_deg"]),
        metavar="DEG",
        help="direction the current flows towards, degrees from north",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any sim.vehicle config key, VALUE in TOML (e.g. start_depth_m=2.0)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an ArduSub parameter at boot (e.g. FS_GCS_ENABLE=3)",
    )
    parser.add_argument(
        "--duration",
        type=finite_in(0.0, None, "s"),
        metavar="S",
        help="stop after this many wall seconds",
    )
    parser.add_argument("--quiet", action="store_true", help="no status line every 10 s")
    parser.add_argument(
        "--json-backend",
        action="store_true",
        help="be ArduPilot SITL's JSON physics backend (MODEL=JSON) instead of the twin autopilot",
    )
    parser.add_argument(
        "--instance",
        type=int,
        default=0,
        metavar="N",
        help="with --json-backend: SITL's instance, served on udp 127.0.0.1:9002+10N (default 0)",
    )
    parser.set_defaults(func=run)


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string


def _pairs(items: list[str], what: str) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("arguments", item, f"expected {what}=VALUE")
        out[key.strip()] = _toml_value(value.strip())
    return out


def config_from_args(args: argparse.Namespace) -> dict[str, Any]:
    from sim.vehicle import PARAMS

    values: dict[str, Any] = {"mavlink": args.mavlink}
    if args.signing_key is not None:
        values["mavlink_signing_key_file"] = args.signing_key
    for key, value in (
        ("depth_m", args.seabed),
        ("current_mps", args.current),
        ("current_heading_deg", args.current_heading),
    ):
        if value is not None:
            values[key] = value
    values.update(_pairs(args.set, "KEY"))
    if args.param:
        values["ardusub"] = {**values.get("ardusub", {}), **_pairs(args.param, "NAME")}
    return PARAMS.load(values, "seapick sim vehicle")


def run(args: argparse.Namespace) -> int:
    try:
        config = config_from_args(args)
    except ConfigError as exc:
        print(f"seapick sim vehicle: {exc}", file=sys.stderr)
        return 2
    if args.json_backend:
        from sim.vehicle.json_cli import run_backend

        return asyncio.run(run_backend(config, args))
    return asyncio.run(_main(config, args))


async def _main(config: dict[str, Any], args: argparse.Namespace) -> int:
    from sim.vehicle.runner import ScaledClock, SimVehicle
    from sim.vehicle.transport import EndpointError

    try:
        vehicle = SimVehicle(config, ScaledClock(args.speed))
        await vehicle.start()
    except (EndpointError, ValueError) as exc:
        print(f"seapick sim vehicle: {exc}", file=sys.stderr)
        return 2
    print(
        f"simulated ArduSub on {vehicle.endpoint} at {args.speed:g}x; seabed {config['depth_m']:g} m, "
        f"current {config['current_mps']:g} m/s. Ctrl-C stops.",
        flush=True,
    )
    task = asyncio.create_task(vehicle.run())
    try:
        await serve(args, lambda: status_line(vehicle))
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        await vehicle.close()
    return 0


async def serve(args: argparse.Namespace, status: Callable[[], str]) -> None:
    """Wait for Ctrl-C, SIGTERM or ``--duration``; print ``status()`` every 10 s unless quiet."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    end = time.monotonic() + args.duration if args.duration is not None else math.inf
    while not stop.is_set() and time.monotonic() < end:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), min(STATUS_EVERY_S, end - time.monotonic()))
        if not args.quiet and not stop.is_set():
            print(status(), flush=True)


def status_line(vehicle: Any) -> str:
    sim = vehicle.sim
    s, ap = sim.physics.state, sim.autopilot
    mode = f"{ap.mode_name} {'armed' if ap.armed else 'disarmed'}" if ap else "rebooting"
    return (
        f"t={sim.elapsed_s:8.1f} s  {mode:20s} depth {s.down_m:6.2f} m  altitude {sim.altitude_m():6.2f} m  "
        f"heading {math.degrees(s.yaw_rad) % 360:5.1f} deg  peers {vehicle.link.peer_count}  "
        f"rtf {vehicle.real_time_factor():.1f}"
    )
