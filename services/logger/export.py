"""``seapick log export``: topics as CSV tables, raw MAVLink as a .tlog.

CSV: one file per topic (``/`` -> ``.`` in the name), columns ``log_time_ns``,
``publish_time_ns``, ``sequence`` and the message's fields flattened with dots
(``position_ned_m.0``); base64 fields (image data, raw frames) are replaced by their length.

.tlog: what MAVProxy, MAVExplorer and QGC read: each MAVLink frame preceded by its time as a
big-endian uint64 of microseconds since the epoch, frames in time order, both directions unless
asked otherwise.
"""

from __future__ import annotations

import base64
import binascii
import contextlib
import csv
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from services.logger.logfile import ChannelInfo, DiveLog, LogMessage
from services.logger.selection import select

MAVLINK_SCHEMA = "seapick.MavlinkPacket"
MAVLINK_MAGIC = (b"\xfd", b"\xfe")  # MAVLink 2 and 1 start bytes


def _base64_fields(channel: ChannelInfo) -> set[str]:
    schema = channel.json_schema or {}
    return {
        k
        for k, v in schema.get("properties", {}).items()
        if isinstance(v, dict) and v.get("contentEncoding") == "base64"
    }


def flatten(value: Any, prefix: str = "", out: dict[str, Any] | None = None) -> dict[str, Any]:
    out = {} if out is None else out
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list):
        if not value and prefix:
            out[prefix] = ""
        for i, v in enumerate(value):
            flatten(v, f"{prefix}.{i}" if prefix else str(i), out)
    else:
        out[prefix or "value"] = value
    return out


def csv_name(topic: str) -> str:
    return topic.replace("/", ".") + ".csv"


@dataclass(frozen=True)
class CsvResult:
    path: Path
    topic: str
    rows: int
    columns: int


def export_csv(
    log: DiveLog,
    directory: Path,
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> list[CsvResult]:
    channels = log.channels()
    topics = select(channels, tuple(include), tuple(exclude))
    topics = {t for t in topics if channels[t].message_encoding == "json"}
    if not topics:
        raise ValueError("no JSON topic matches (see `seapick log info` for the topics)")
    directory.mkdir(parents=True, exist_ok=True)
    hidden = {t: _base64_fields(channels[t]) for t in topics}

    def rows() -> Iterator[tuple[str, dict[str, Any]]]:
        for m in log.messages(topics, start_ns, end_ns):
            t = m.channel.topic
            try:
                doc = m.json()
            except ValueError:
                doc = {"undecodable": m.data[:200].decode("utf-8", "replace")}
            if isinstance(doc, dict):
                for field_name in hidden[t] & doc.keys():
                    value = doc.pop(field_name)
                    doc[f"{field_name}_bytes"] = (
                        len(base64.b64decode(value)) if isinstance(value, str) else 0
                    )
            yield (
                t,
                {
                    "log_time_ns": m.log_time_ns,
                    "publish_time_ns": m.publish_time_ns,
                    "sequence": m.sequence,
                    **flatten(doc),
                },
            )

    # Two passes, so memory does not grow with the length of the window: the columns first
    # (a CSV header needs them all), then the rows straight to the files.
    columns: dict[str, dict[str, None]] = {t: {} for t in topics}
    for t, row in rows():
        columns[t].update(dict.fromkeys(row))
    counts = dict.fromkeys(topics, 0)
    with contextlib.ExitStack() as files:
        writers = {}
        for t in sorted(topics):
            f = files.enter_context(open(directory / csv_name(t), "w", newline=""))
            writers[t] = csv.DictWriter(f, fieldnames=list(columns[t]), restval="")
            writers[t].writeheader()
        for t, row in rows():
            writers[t].writerow(row)
            counts[t] += 1
    return [
        CsvResult(directory / csv_name(t), t, counts[t], len(columns[t])) for t in sorted(topics)
    ]


@dataclass(frozen=True)
class TlogResult:
    path: Path
    packets: int
    topics: tuple[str, ...]
    skipped: int  # messages that were not a MAVLink frame


def mavlink_topics(log: DiveLog, include: Iterable[str] = ()) -> set[str]:
    channels = log.channels()
    include = tuple(include)
    if include:
        return select(channels, include)
    return {t for t, c in channels.items() if c.schema_name == MAVLINK_SCHEMA}


def mavlink_frames(
    messages: Iterable[LogMessage], direction: str = "both", clock: str = "stamp"
) -> Iterator[tuple[int, bytes]]:
    """(time µs, frame) of each MavlinkPacket message; ``clock``: ``stamp`` (the packet's
    stamp: sim time in a simulation) or ``log`` (when the logger received it)."""
    for m in messages:
        try:
            doc = m.json()
            frame = base64.b64decode(doc["data"], validate=True)
            if "msgid" not in doc or frame[:1] not in MAVLINK_MAGIC:
                raise ValueError("not a MAVLink frame")
            if direction != "both" and doc.get("direction") != direction:
                continue
        except (ValueError, KeyError, TypeError, binascii.Error):
            yield -1, b""
            continue
        t_ns = m.publish_time_ns if clock == "stamp" and m.publish_time_ns > 0 else m.log_time_ns
        yield t_ns // 1000, frame


def export_tlog(
    log: DiveLog,
    path: Path,
    include: Iterable[str] = (),
    direction: str = "both",
    clock: str = "stamp",
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> TlogResult:
    if direction not in ("rx", "tx", "both"):
        raise ValueError(f"bad direction {direction!r}: rx, tx or both")
    topics = mavlink_topics(log, include)
    if not topics:
        raise ValueError(
            f"no {MAVLINK_SCHEMA} channel in this log (is the vehicle service's "
            "vehicle/mavlink recorded?)"
        )
    packets = skipped = 0
    last_us = 0
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        for t_us, frame in mavlink_frames(log.messages(topics, start_ns, end_ns), direction, clock):
            if t_us < 0:
                skipped += 1
                continue
            last_us = max(last_us, t_us)  # readers expect time to run forward
            f.write(struct.pack(">Q", last_us))
            f.write(frame)
            packets += 1
    return TlogResult(path, packets, tuple(sorted(topics)), skipped)
