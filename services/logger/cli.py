"""``seapick log info|plot|export|frames|recover``: the dive-log tools.

FILE arguments are MCAP parts or dive folders (their parts are read as one log). Cut files
(a killed logger) are read too; ``recover`` turns one into a valid, indexed MCAP.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from services.logger.logfile import DiveLog, LogError
from shared.cliargs import finite_in, writable_dir, writable_path

NS = 1_000_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="log_command", metavar="TOOL")
    parser.set_defaults(func=lambda _a: (parser.print_help(), 2)[1])

    p = sub.add_parser(
        "info", help="duration, topics (counts, rates, schemas), metadata, events, gaps"
    )
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--validate",
        action="store_true",
        help="check every message against its channel's JSON Schema",
    )
    p.add_argument(
        "--events",
        action="append",
        metavar="GLOB",
        help="topics that carry mission events (default: */sequencer/event*)",
    )
    p.set_defaults(func=cmd_info)

    p = sub.add_parser(
        "plot", help="HTML report and PNGs: depth, heading, track, arm, pressures, mission"
    )
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument(
        "-o",
        "--output",
        type=writable_path(".html", ".htm"),
        default="report.html",
        help="HTML report (default report.html)",
    )
    p.add_argument(
        "--png", type=writable_dir, metavar="DIR", help="also write each plot as DIR/<name>.png"
    )
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "export",
        help="topics as CSV (--csv DIR), the raw MAVLink as a .tlog, a camera's H.264 as MP4",
    )
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument(
        "--topics", nargs="+", default=[], metavar="GLOB", help="topics to export (default all)"
    )
    p.add_argument("--exclude", nargs="+", default=[], metavar="GLOB")
    p.add_argument(
        "--csv", type=writable_dir, metavar="DIR", help="write one CSV per topic into DIR"
    )
    p.add_argument(
        "--tlog",
        type=writable_path(),
        metavar="OUT",
        help="write the vehicle's raw MAVLink as a .tlog",
    )
    p.add_argument(
        "--video",
        metavar="CAMERA",
        help="write CAMERA's recorded H.264 (camera/<name>/video) as an MP4 (-o), not re-encoded",
    )
    p.add_argument("-o", "--output", metavar="FILE.mp4", help="the MP4 of --video")
    p.add_argument(
        "--direction",
        choices=("rx", "tx", "both"),
        default="both",
        help="MAVLink direction for the .tlog (default both)",
    )
    p.add_argument(
        "--tlog-clock",
        choices=("stamp", "log"),
        default="stamp",
        help=".tlog times: the packets' stamps (sim time in a simulation) or receive times",
    )
    p.add_argument("--start", help="seconds from the start, epoch seconds or an ISO time")
    p.add_argument("--end", help="seconds from the start, epoch seconds or an ISO time")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("frames", help="a camera's frames as JPEG files or an MP4")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--camera", default="", help="camera name, e.g. top or side")
    p.add_argument(
        "--topic", default="", metavar="GLOB", help="the image topic (instead of --camera)"
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        type=_frames_output,
        help="folder for JPEGs, or a .mp4 file",
    )
    p.add_argument(
        "--fps",
        type=finite_in(0.0, 240.0, "Hz"),
        default=0.0,
        help="MP4 frame rate, up to 240 (default 0: as recorded)",
    )
    p.add_argument("--start", help="seconds from the start, epoch seconds or an ISO time")
    p.add_argument("--end", help="seconds from the start, epoch seconds or an ISO time")
    p.set_defaults(func=cmd_frames)

    p = sub.add_parser("recover", help="rebuild a valid, indexed MCAP from a cut or damaged one")
    p.add_argument("file", metavar="FILE")
    p.add_argument(
        "-o", "--output", type=writable_path(), help="output file (default FILE.recovered.mcap)"
    )
    p.set_defaults(func=cmd_recover)


def _frames_output(text: str) -> str:
    return (writable_path(".mp4") if text.lower().endswith(".mp4") else writable_dir)(text)


def _fail(message: str) -> int:
    print(f"seapick log: {message}", file=sys.stderr)
    return 2


def _open(files: list[str]) -> DiveLog:
    return DiveLog(files)


def _window(log: DiveLog, args: argparse.Namespace) -> tuple[int | None, int | None]:
    if not (args.start or args.end):
        return None, None
    from services.logger.info import summarize
    from services.logger.selection import time_window

    info = summarize(log, event_topics=())
    return time_window(args.start, args.end, info.start_ns, info.end_ns)


def _utc(ns: int) -> str:
    return (
        time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns / NS)) + f".{ns % NS // 1_000_000:03d}Z"
    )


def cmd_info(args: argparse.Namespace) -> int:
    from services.logger.info import EVENT_TOPICS, summarize

    try:
        info = summarize(_open(args.files), args.validate, tuple(args.events or EVENT_TOPICS))
    except (LogError, ValueError) as exc:
        return _fail(str(exc))
    if args.json:
        print(json.dumps(info.to_json()))
        return 1 if args.validate and any(t.invalid for t in info.topics.values()) else 0
    print_info(info)
    return 1 if args.validate and any(t.invalid for t in info.topics.values()) else 0


def print_info(info) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    if not con.is_terminal:  # a pipe or a file: do not squeeze the tables into 80 columns
        con = Console(width=140)
    con.print(
        f"[bold]{info.messages} messages[/] over {info.duration_s:.1f} s "
        f"({_utc(info.start_ns)} .. {_utc(info.end_ns)})"
    )
    files = Table(title="files")
    for col in ("file", "MiB", "messages", "state"):
        files.add_column(col)
    for f in info.files:
        state = "indexed" if f["indexed"] else f"not indexed: {f['problem']} (seapick log recover)"
        files.add_row(f["file"], f"{f['bytes'] / 2**20:.1f}", str(f["messages"]), state)
    con.print(files)
    prefixes = {"/".join(st.topic.split("/")[:2]) for st in info.topics.values()}
    strip = prefixes.pop() + "/" if len(prefixes) == 1 else ""
    t = Table(title=f"topics (under {strip})" if strip else "topics")
    for col in ("topic", "schema", "messages", "Hz", "MiB", "gaps") + (
        ("invalid",) if info.validated else ()
    ):
        t.add_column(
            col,
            justify="right" if col in ("messages", "Hz", "MiB", "gaps", "invalid") else "left",
            overflow="fold",
        )
    for st in sorted(info.topics.values(), key=lambda s: s.topic):
        gaps = st.gaps()
        rate = f"{st.rate_hz():.2f}" if st.count >= 3 else ""
        row = [
            st.topic.removeprefix(strip),
            st.schema or st.encoding,
            str(st.count),
            rate,
            f"{st.bytes / 2**20:.2f}",
            f"{len(gaps)} (max {max(d for _, d in gaps):.1f} s)" if gaps else "0",
        ]
        if info.validated:
            row.append(f"{st.invalid} {st.first_invalid}" if st.invalid else "0")
        t.add_row(*row)
    con.print(t)
    for file, name, data in info.metadata:
        if name in ("seapick.dive", "seapick.calibration", "seapick.recovered"):
            keys = (
                data
                if name != "seapick.calibration"
                else {k: v for k, v in data.items() if k in ("file", "sha256", "format")}
            )
            con.print(
                f"[bold]{name}[/] ({file}): " + ", ".join(f"{k}={v}" for k, v in keys.items() if v)
            )
    if info.attachments:
        con.print(
            "attachments: " + ", ".join(f"{n} ({b} B, {f})" for f, n, _m, b in info.attachments)
        )
    for f, start, length in info.part_gaps:
        con.print(f"[yellow]gap of {length:.1f} s after {f} (logger restart?) at {_utc(start)}[/]")
    if info.events:
        ev = Table(title="mission events")
        for col in ("t (s)", "topic", "event"):
            ev.add_column(col)
        for t_ns, topic, body in info.events:
            if isinstance(body, dict):
                body = {
                    k: v for k, v in body.items() if k != "stamp_ns" and v not in (None, "", [])
                }
            ev.add_row(
                f"{(t_ns - info.start_ns) / NS:.1f}",
                topic.rsplit("/", 1)[-1],
                json.dumps(body)[:150],
            )
        con.print(ev)


def cmd_plot(args: argparse.Namespace) -> int:
    from services.logger.info import summarize
    from services.logger.plots import render

    try:
        log = _open(args.files)
        info = summarize(log)
        drawn = render(log, info, Path(args.output), Path(args.png) if args.png else None)
    except (LogError, ValueError) as exc:
        return _fail(str(exc))
    missing = [k for k, v in drawn.items() if not v]
    print(
        f"{args.output}: {len(drawn) - len(missing)} of {len(drawn)} plots"
        + (f" (no data for {', '.join(missing)})" if missing else "")
    )
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from services.logger.export import export_csv, export_tlog

    if not args.csv and not args.tlog and not args.video:
        return _fail("export: give --csv DIR, --tlog OUT and/or --video CAMERA -o FILE.mp4")
    if bool(args.video) != bool(args.output):
        return _fail("export: --video CAMERA and -o FILE.mp4 go together")
    try:
        log = _open(args.files)
        start, end = _window(log, args)
        if args.csv:
            for r in export_csv(log, Path(args.csv), args.topics, args.exclude, start, end):
                print(f"{r.path}: {r.rows} rows, {r.columns} columns")
        if args.tlog:
            r = export_tlog(
                log,
                Path(args.tlog),
                args.topics if not args.csv else (),
                args.direction,
                args.tlog_clock,
                start,
                end,
            )
            print(
                f"{r.path}: {r.packets} MAVLink frames from {', '.join(r.topics)}"
                + (f" ({r.skipped} messages were not frames)" if r.skipped else "")
            )
        if args.video:
            from services.logger.video import export_video

            v = export_video(log, Path(args.output), args.video, start, end)
            print(
                f"{v.output}: {v.frames} of {v.logged} frames from {v.topic}, "
                f"{v.size[0]}x{v.size[1]}, {v.duration_s:.1f} s"
                + (f" ({v.before_keyframe} before the first keyframe)" if v.before_keyframe else "")
                + (f" ({v.bad} not H.264)" if v.bad else "")
            )
    except (LogError, ValueError, OSError) as exc:
        return _fail(str(exc))
    return 0


def cmd_frames(args: argparse.Namespace) -> int:
    from services.logger.frames import export_frames

    if not args.camera and not args.topic:
        return _fail("frames: give --camera NAME or --topic GLOB")
    out = Path(args.output)
    try:
        log = _open(args.files)
        start, end = _window(log, args)
        r = export_frames(
            log, out, args.camera, args.topic, out.suffix.lower() == ".mp4", args.fps, start, end
        )
    except (LogError, ValueError, OSError) as exc:
        return _fail(str(exc))
    print(
        f"{r.output}: {r.frames} frames from {r.topic} at {r.fps:.1f} fps"
        + (f" ({r.skipped} undecodable)" if r.skipped else "")
    )
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from services.logger.recover import recover
    from services.logger.scan import NotMcap

    try:
        report = recover(args.file, args.output)
    except FileNotFoundError:
        return _fail(f"recover: {args.file}: no such file")
    except (NotMcap, ValueError, OSError) as exc:
        return _fail(f"recover: {args.file}: {exc}")
    print(report.summary())
    return 0
