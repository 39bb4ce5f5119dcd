"""``seapick replay FILE...``: republish a dive log onto Zenoh with its keys, encodings and timing.

Keys while it runs (on a terminal): space pause/resume, → step one message (paused), ↑/↓ rate,
q quit. ``--clock`` publishes ``sim/clock`` from the replay's position so services can run
against it (the recorded clock is then not replayed).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import msgspec
import zenoh

from services.logger.logfile import DiveLog, LogError, LogMessage
from services.logger.replay import (
    RATE_MAX,
    RATE_MIN,
    ClockMap,
    Player,
    Prefetch,
    Timeline,
    check_rate,
    qos_class,
)
from services.logger.selection import Remap, matches, remap, select, time_window
from shared.bus import ZenohSettings
from shared.bus.qos import QOS
from shared.cliargs import finite_in, writable_path
from shared.messages import Clock, encode, encoding_of

NS = 1_000_000_000
CLOCK_GLOB = "seapick/*/sim/clock"


def _rate(text: str) -> float:
    try:
        return check_rate(float(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            str(exc) if "outside" in str(exc) else f"not a number: {text!r}"
        ) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="MCAP parts or dive folders")
    parser.add_argument(
        "--rate", type=_rate, default=1.0, help=f"speed factor {RATE_MIN:g}..{RATE_MAX:g}"
    )
    parser.add_argument("--start", help="seconds from the start, epoch seconds or an ISO time")
    parser.add_argument("--end", help="seconds from the start, epoch seconds or an ISO time")
    parser.add_argument("--topics", nargs="+", default=[], metavar="GLOB", help="only these topics")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="GLOB", help="not these topics")
    parser.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="OLD=NEW",
        help="publish keys under OLD (a key or prefix) under NEW instead",
    )
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--paused", action="store_true", help="start paused (space to play)")
    parser.add_argument("--clock", action="store_true", help="publish sim/clock from the replay")
    parser.add_argument(
        "--clock-hz",
        type=finite_in(1.0, 1000.0, "Hz"),
        default=100.0,
        help="sim/clock rate, 1..1000 (wall Hz)",
    )
    parser.add_argument("--vehicle", help="vehicle of the published sim/clock (default: the log's)")
    parser.add_argument(
        "--delay",
        type=finite_in(0.0, 60.0, "s"),
        default=0.5,
        help="seconds to wait after joining Zenoh before publishing, 0..60",
    )
    parser.add_argument(
        "--connect",
        action="append",
        help="Zenoh endpoint (default: $SEAPICK_ZENOH_CONNECT or tcp/127.0.0.1:7447)",
    )
    parser.add_argument("--no-keys", action="store_true", help="do not read keys from the terminal")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--stats",
        type=writable_path(),
        metavar="FILE",
        help="write counts and timing figures as JSON",
    )
    parser.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"seapick replay: {message}", file=sys.stderr)
    return 2


def _clock_map(log: DiveLog, topics: set[str], start: int, end: int) -> ClockMap:
    logs, stamps, speeds = [], [], []
    decoder = msgspec.json.Decoder(Clock)
    for m in log.messages(topics, start, end):
        try:
            c = decoder.decode(m.data)
        except (msgspec.DecodeError, msgspec.ValidationError):
            continue
        logs.append(m.log_time_ns)
        stamps.append(c.stamp_ns)
        speeds.append(c.speed)
    return ClockMap(logs, stamps, speeds)


def _vehicle(topics: list[str]) -> str:
    counts = Counter(
        t.split("/")[1] for t in topics if t.startswith("seapick/") and t.count("/") >= 2
    )
    return counts.most_common(1)[0][0] if counts else "rov1"


class Publishers:
    """One Zenoh publisher per (remapped) key, with the recorded encoding and the table's QoS."""

    def __init__(self, session: zenoh.Session, rules: list[Remap]) -> None:
        self._session, self._rules = session, rules
        self._pubs: dict[str, zenoh.Publisher] = {}
        self.count: Counter[str] = Counter()

    def get(self, key: str, encoding: str) -> zenoh.Publisher:
        out = remap(key, self._rules)
        pub = self._pubs.get(out)
        if pub is None:
            q = QOS[qos_class(out)]
            pub = self._pubs[out] = self._session.declare_publisher(
                out,
                encoding=zenoh.Encoding(encoding),
                congestion_control=q.congestion_control,
                priority=q.priority,
                express=q.express,
            )
        return pub

    def publish(self, m: LogMessage) -> None:
        self.get(m.channel.topic, m.channel.zenoh_encoding).put(m.data)
        self.count[m.channel.topic] += 1

    def close(self) -> None:
        for p in self._pubs.values():
            p.undeclare()


WARM_UP_QUERIES = 4
WARM_UP_BYTES = 256 << 10  # about a 720p JPEG frame
WARM_UP_KEY = "@/*/router"  # the router's admin space: it is always there to receive it


def warm_up_link(session: zenoh.Session, timeout_s: float = 0.5) -> None:
    """Send a few frame-sized queries to the router before the timeline starts.

    The first large (fragmented) messages on a new link took 13-20 ms each to put, and at
    --rate 10 every message due behind them was late: that was the replay's p99 of ~20-30 ms
    (tests/bench/replay.py). Queries to the router's admin space carry the same sizes over the
    same link with no data on the replayed keys; whether the router answers (an ACL may deny
    it) does not matter, only that they crossed. A session that fails here (the router went
    away) is left to the replay itself, which reports it: the warm-up is only an optimisation."""
    payload = bytes(WARM_UP_BYTES)
    try:
        pending = [
            session.get(WARM_UP_KEY, payload=payload, timeout=timeout_s)
            for _ in range(WARM_UP_QUERIES)
        ]
        for replies in pending:
            for _ in replies:  # until the router's reply or the timeout
                pass
    except zenoh.ZError as exc:
        print(f"seapick replay: link warm-up skipped: {exc}", file=sys.stderr)


def _open_session(args: argparse.Namespace) -> zenoh.Session:
    env = ZenohSettings.from_env()
    connect = tuple(args.connect or env.connect or ("tcp/127.0.0.1:7447",))
    return zenoh.open(
        ZenohSettings(
            mode="client", connect=connect, listen=(), config_file=env.config_file
        ).to_config()
    )


def run(args: argparse.Namespace) -> int:
    try:
        rules = [Remap.parse(r) for r in args.remap]
        if not 1.0 <= args.clock_hz <= 1000.0:
            raise ValueError(f"--clock-hz {args.clock_hz:g} is outside 1..1000")
        if args.delay < 0:
            raise ValueError("--delay must be >= 0")
        log = DiveLog(args.files)
        first, last = log.time_range()
        start, end = time_window(args.start, args.end, first, last)
        channels = log.channels()
        topics = select(channels, args.topics, args.exclude)
        clock_topics = {t for t in channels if matches(t, (CLOCK_GLOB,))}
        if args.clock:
            topics -= clock_topics
        if not topics:
            raise ValueError("no topic to replay (see `seapick log info` for the topics)")
        clock_map = _clock_map(log, clock_topics, start, end) if args.clock else None
    except (LogError, ValueError, OSError) as exc:
        return _fail(str(exc))
    try:
        session = _open_session(args)
    except zenoh.ZError as exc:
        return _fail(f"cannot join Zenoh: {exc}")
    publishers = Publishers(session, rules)
    # A thread that wakes for a due message gets the GIL within 0.2 ms, not Python's default 5 ms.
    sys.setswitchinterval(2e-4)
    try:
        for topic in sorted(topics):  # declared before the start, not at a key's first message
            publishers.get(topic, channels[topic].zenoh_encoding)
        time.sleep(args.delay)  # let subscribers' declarations reach us
        warm_up_link(session)
        timeline = Timeline(start, args.rate, args.paused)
        prefetch = Prefetch(lambda: log.messages(topics, start, end), args.loop)
        player = Player(prefetch, timeline, start, publishers.publish, end)
        clock_stop = threading.Event()
        threads = [threading.Thread(target=player.run, name="replay-play", daemon=True)]
        if clock_map is not None:
            vehicle = args.vehicle or _vehicle(sorted(clock_topics) or sorted(topics))
            clock_key = remap(f"seapick/{vehicle}/sim/clock", rules)
            threads.append(
                threading.Thread(
                    target=_publish_clock,
                    daemon=True,
                    args=(session, clock_key, player, clock_map, args.clock_hz, clock_stop),
                )
            )
        for t in threads:
            t.start()
        wall0 = time.monotonic()
        _ui(args, player, start, end)
        clock_stop.set()
        for t in threads:
            t.join(1.0)
        elapsed = time.monotonic() - wall0
    except KeyboardInterrupt:
        player.quit()
        return 130
    finally:
        publishers.close()
        session.close()
    stats = player.stats
    late = stats.lateness_ms()
    summary = (
        f"replayed {stats.published} messages on {len(publishers.count)} topics in {elapsed:.1f} s"
        + (f" ({stats.loops} loops)" if stats.loops else "")
        + (
            f"; lateness median {late['median']:.3f} ms, p99 {late['p99']:.3f} ms, "
            f"max {late['max']:.3f} ms"
            if late
            else ""
        )
    )
    print(summary, file=sys.stderr)
    if args.stats:
        Path(args.stats).write_text(
            json.dumps(
                {
                    "published": stats.published,
                    "loops": stats.loops,
                    "elapsed_s": elapsed,
                    "topics": dict(publishers.count),
                    "lateness_ms": late,
                }
            )
            + "\n"
        )
    if prefetch.error is not None:
        return _fail(f"reading the log failed: {prefetch.error}")
    return 0


def _publish_clock(
    session: zenoh.Session,
    key: str,
    player: Player,
    clock_map: ClockMap,
    hz: float,
    stop: threading.Event,
) -> None:
    q = QOS["telemetry"]
    pub = session.declare_publisher(
        key,
        encoding=zenoh.Encoding(encoding_of(Clock)),
        congestion_control=q.congestion_control,
        priority=q.priority,
        express=q.express,
    )
    try:
        period = 1.0 / hz
        next_t = time.monotonic()
        while not stop.is_set() and not player.done.is_set():
            pos, rate, paused = player.state()
            speed = max(rate * clock_map.speed(pos), 1e-6)
            pub.put(
                encode(Clock(stamp_ns=max(clock_map.stamp(pos), 0), speed=speed, paused=paused))
            )
            next_t += period
            stop.wait(max(0.0, next_t - time.monotonic()))
    finally:
        pub.undeclare()


def _ui(args: argparse.Namespace, player: Player, start: int, end: int) -> None:
    """Keys and the progress bar until the player is done."""
    from services.logger.keys import TerminalKeys

    def on_key(command: str) -> None:
        if command == "toggle":
            player.toggle()
        elif command == "step":
            player.step()
        elif command in ("faster", "slower"):
            player.change_rate(command == "faster")
        elif command == "quit":
            player.quit()

    show = not args.no_progress and sys.stderr.isatty()
    keys = TerminalKeys(on_key) if not args.no_keys else None
    total = max(end - start, 1) / NS
    try:
        if keys is not None:
            keys.__enter__()
        _, rate, paused = player.state()
        print(
            f"seapick replay: {total:.1f} s of log at x{rate:g}"
            + (" (paused: space plays)" if paused else "")
            + (
                "; keys: space pause/resume, → step, ↑/↓ rate, q quit"
                if keys is not None and keys.active
                else ""
            ),
            file=sys.stderr,
            flush=True,
        )
        if not show:
            player.done.wait()
            return
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn

        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:.1f}/{task.total:.1f} s  {task.fields[msgs]} msgs"),
            console=Console(stderr=True),
            transient=False,
        ) as bar:
            task = bar.add_task("replay", total=total, msgs=0)
            while not player.done.wait(0.1):
                pos, rate, paused = player.state()
                label = f"{'paused' if paused else 'playing'} x{rate:g}"
                bar.update(
                    task,
                    completed=(pos - start) / NS,
                    description=label,
                    msgs=player.stats.published,
                )
            bar.update(task, completed=total, msgs=player.stats.published, description="done")
    finally:
        if keys is not None:
            keys.__exit__(None, None, None)
