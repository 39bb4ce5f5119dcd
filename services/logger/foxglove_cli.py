"""``seapick foxglove``: watch a dive live in Foxglove, with the layout of its logs.

Bridges the live Zenoh keys to Foxglove's WebSocket protocol (the foxglove-sdk server): one
Foxglove channel per key, topic = the Zenoh key, JSON with the same JSON Schemas the logger
declares in MCAP. Open Foxglove, "Open connection" -> "Foxglove WebSocket", ws://HOST:PORT,
and import deploy/foxglove/seapick.json as the layout (``--write-layout`` makes one for another
vehicle). Samples that are not JSON are not bridged (counted).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import zenoh

from services.logger.channels import ChannelCatalog
from shared.bus import ZenohSettings
from shared.cliargs import finite_in, int_in, writable_path

DEFAULT_PORT = 8765


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", default="rov1", help="vehicle id (default rov1; * for all)")
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0: all)")
    parser.add_argument(
        "--port",
        type=int_in(1, 65535),
        default=DEFAULT_PORT,
        help=f"WebSocket port ({DEFAULT_PORT})",
    )
    parser.add_argument(
        "--extra-keys",
        nargs="+",
        default=[],
        metavar="KEYEXPR",
        help="more key expressions to bridge (e.g. a BlueOS vehicle's)",
    )
    parser.add_argument(
        "--connect",
        action="append",
        help="Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--duration",
        type=finite_in(0.0, None, "s"),
        default=0.0,
        help="stop after this many seconds (0: until Ctrl-C)",
    )
    parser.add_argument(
        "--write-layout",
        type=writable_path(),
        metavar="FILE",
        help="write the Foxglove layout for --vehicle to FILE and exit",
    )
    parser.set_defaults(func=run)


class Bridge:
    """Zenoh samples -> foxglove-sdk channels (created on first sight of a key)."""

    def __init__(self, foxglove, context=None) -> None:
        self._fg = foxglove
        self._context = context
        self._catalog = ChannelCatalog()
        self._channels: dict[tuple[str, str], object] = {}
        self._lock = threading.Lock()
        self.forwarded: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()

    def channel(self, key: str, encoding: str):
        ident = (key, encoding)
        ch = self._channels.get(ident)
        if ch is not None:
            return ch
        with self._lock:
            ch = self._channels.get(ident)
            if ch is None:
                spec = self._catalog.spec(key, encoding)
                if spec.message_encoding != "json":
                    ch = False
                else:
                    schema = self._fg.Schema(
                        name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
                    )
                    ch = self._fg.Channel(
                        key,
                        message_encoding="json",
                        schema=schema,
                        metadata=dict(spec.metadata),
                        context=self._context,
                    )
                self._channels[ident] = ch
        return ch

    def on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        ch = self.channel(key, str(sample.encoding))
        if ch is False:
            self.skipped[key] += 1
            return
        ch.log(sample.payload.to_bytes(), log_time=time.time_ns())
        self.forwarded[key] += 1


def run(args: argparse.Namespace) -> int:
    if args.write_layout:
        from services.logger.layout import layout

        Path(args.write_layout).write_text(json.dumps(layout(args.vehicle), indent=2) + "\n")
        print(f"{args.write_layout}: Foxglove layout for vehicle {args.vehicle}")
        return 0
    if not 0 < args.port < 65536:
        print(f"seapick foxglove: bad port {args.port}", file=sys.stderr)
        return 2
    try:
        import foxglove
    except ImportError:
        print(
            "seapick foxglove: needs the foxglove-sdk package (pip install foxglove-sdk)",
            file=sys.stderr,
        )
        return 2
    env = ZenohSettings.from_env()
    connect = tuple(args.connect or env.connect or ("tcp/127.0.0.1:7447",))
    try:
        session = zenoh.open(
            ZenohSettings(
                mode="client", connect=connect, listen=(), config_file=env.config_file
            ).to_config()
        )
    except zenoh.ZError as exc:
        print(
            f"seapick foxglove: cannot join Zenoh at {', '.join(connect)}: {exc}", file=sys.stderr
        )
        return 2
    try:
        server = foxglove.start_server(
            name=f"seapick {args.vehicle}", host=args.host, port=args.port
        )
    except Exception as exc:  # the sdk raises its own error types (port in use, bad host)
        session.close()
        print(f"seapick foxglove: cannot serve on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    bridge = Bridge(foxglove)
    keys = [f"seapick/{args.vehicle}/**", *args.extra_keys]
    subs = [session.declare_subscriber(k, bridge.on_sample) for k in keys]
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(
        f"seapick foxglove: ws://{args.host}:{server.port} bridging {', '.join(keys)} "
        f"(Zenoh {', '.join(connect)})",
        flush=True,
    )
    try:
        deadline = time.monotonic() + args.duration if args.duration > 0 else None
        while not stop.wait(0.5):
            if deadline is not None and time.monotonic() >= deadline:
                break
    finally:
        for s in subs:
            s.undeclare()
        server.stop()
        session.close()
    skipped = sum(bridge.skipped.values())
    print(
        f"seapick foxglove: forwarded {sum(bridge.forwarded.values())} messages on "
        f"{len(bridge.forwarded)} topics" + (f", skipped {skipped} non-JSON" if skipped else "")
    )
    return 0
