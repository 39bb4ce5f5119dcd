"""``seapick camera list`` and ``seapick camera snapshot <name> -o frame.jpg`` (a running stack).

Both ask the camera services directly (``camera/<name>/info``, ``camera/<name>/snapshot``), so
they work from any machine that reaches the vehicle's Zenoh network.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shared.cliargs import finite_in, writable_path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="camera_command", metavar="COMMAND")
    ls = sub.add_parser("list", help="the cameras that answer, their source, rate and state")
    _common(ls)
    ls.add_argument("--json", action="store_true", help="print JSON")
    ls.set_defaults(func=run_list)
    snap = sub.add_parser("snapshot", help="save the newest frame of one camera")
    snap.add_argument("name", help="camera name (see seapick camera list)")
    snap.add_argument(
        "-o",
        "--output",
        type=writable_path(),
        default="frame.jpg",
        help="file to write (default frame.jpg)",
    )
    _common(snap)
    snap.set_defaults(func=run_snapshot)
    parser.set_defaults(func=lambda _a: (parser.print_help(), 2)[1])


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--connect",
        action="append",
        help="Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or tcp/127.0.0.1:7447)",
    )
    p.add_argument("--vehicle", default="rov1", help="vehicle id (default rov1)")
    p.add_argument(
        "--timeout",
        type=finite_in(0.0, 60.0, "s", lo_open=True),
        default=3.0,
        help="seconds to wait for answers, up to 60 (default 3)",
    )


def _open(args: argparse.Namespace, prog: str):
    import zenoh

    from shared.bus import Bus, ZenohSettings

    env = ZenohSettings.from_env(mode="client")
    connect = tuple(args.connect or env.connect or ("tcp/127.0.0.1:7447",))
    settings = ZenohSettings(mode="client", connect=connect, listen=(), config_file=env.config_file)
    try:
        return Bus.open(args.vehicle, "camera-cli", settings)
    except (zenoh.ZError, ValueError) as exc:
        print(f"{prog}: cannot reach Zenoh at {', '.join(connect)}: {exc}", file=sys.stderr)
        return None


def collect_infos(bus, timeout_s: float) -> list:
    """Every camera's CameraInfo (one query on camera/*/info)."""
    import zenoh

    from shared.messages import CameraInfo, DecodeError, Empty, decode, encode, encoding_of
    from shared.topics import topic

    info = topic("camera/{camera}/info")
    out = []
    # every camera's queryable, not just the best match, and no consolidation: the replies
    # all carry the query's key expression, so Zenoh would keep only one of them
    replies = bus.session.get(
        bus.pattern(info),
        payload=encode(Empty()),
        encoding=zenoh.Encoding(encoding_of(Empty)),
        timeout=timeout_s,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            out.append(decode(reply.ok.payload.to_bytes(), CameraInfo))
        except DecodeError:
            continue
    return sorted(out, key=lambda i: i.camera)


def run_list(args: argparse.Namespace) -> int:
    bus = _open(args, "seapick camera list")
    if bus is None:
        return 2
    try:
        infos = collect_infos(bus, args.timeout)
    finally:
        bus.close()
    if args.json:
        import msgspec

        print(msgspec.json.encode(infos).decode())
        return 0
    if not infos:
        print(f"no camera answers on seapick/{args.vehicle}/camera/*/info", file=sys.stderr)
        return 1
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"cameras of {args.vehicle}")
    for col in (
        "camera",
        "instance",
        "source",
        "size",
        "fps",
        "frames",
        "drops",
        "reconnects",
        "state",
    ):
        t.add_column(col)
    for i in infos:
        state = i.state if i.connected else f"{i.state} (disconnected)"
        if i.last_error and i.state != "ok":
            state += f": {i.last_error}"
        t.add_row(
            i.camera,
            i.instance,
            i.source,
            f"{i.width}x{i.height}",
            f"{i.fps:.1f}",
            str(i.frames),
            str(i.drops),
            str(i.reconnects),
            state,
        )
    Console().print(t)
    return 0


def run_snapshot(args: argparse.Namespace) -> int:
    from shared.bus import CommandFailed
    from shared.messages import Empty
    from shared.topics import topic

    prog = f"seapick camera snapshot {args.name}"
    try:
        topic("camera/{camera}/snapshot").relative(camera=args.name)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    out = Path(args.output)
    bus = _open(args, prog)
    if bus is None:
        return 2
    try:
        frame = bus.request(
            topic("camera/{camera}/snapshot"), Empty(), timeout=args.timeout, camera=args.name
        )
    except CommandFailed as exc:
        print(f"{prog}: {exc} (is the stack running? see seapick camera list)", file=sys.stderr)
        return 1
    finally:
        bus.close()
    try:
        out.write_bytes(frame.data)
    except OSError as exc:
        print(f"{prog}: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    print(
        f"{out}: frame {frame.sequence} of camera {args.name} ({len(frame.data) // 1024} KiB, {frame.format})"
    )
    return 0
