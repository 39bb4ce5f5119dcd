"""Reading dive logs: one or more MCAP parts (or dive folders) as one time-ordered log.

An indexed file is read through its summary; a file without one (a logger was killed) is
scanned record by record, so every tool also works on a cut file (``log recover`` makes it
indexed for other programs).
"""

from __future__ import annotations

import heapq
import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema

from services.logger.scan import NotMcap, ScanEnd, scan

_REORDER_WINDOW = 4096  # a scanned file is nearly in log_time order; this fixes the rest


class LogError(ValueError):
    """A path that is not a readable dive log (the message says which and why)."""


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes = field(repr=False)
    metadata: tuple[tuple[str, str], ...] = ()

    @property
    def zenoh_encoding(self) -> str:
        meta = dict(self.metadata)
        if "zenoh_encoding" in meta:
            return meta["zenoh_encoding"]
        if self.message_encoding == "json":
            return (
                f"application/json;{self.schema_name}" if self.schema_name else "application/json"
            )
        return "zenoh/bytes"

    @cached_property
    def json_schema(self) -> dict[str, Any] | None:
        if self.schema_encoding != "jsonschema" or not self.schema_data:
            return None
        return json.loads(self.schema_data)


@dataclass(frozen=True)
class LogMessage:
    channel: ChannelInfo
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    part: int  # index of the file in the log

    def json(self) -> Any:
        return json.loads(self.data)


def _channel(ch: Channel, schema: Schema | None) -> ChannelInfo:
    meta = tuple(sorted(ch.metadata.items()))
    if schema is None:
        return ChannelInfo(
            ch.topic, ch.message_encoding, dict(meta).get("schema_name", ""), "", b"", meta
        )
    return ChannelInfo(
        ch.topic, ch.message_encoding, schema.name, schema.encoding, schema.data, meta
    )


class LogPart:
    """One MCAP file."""

    def __init__(self, path: Path, index: int) -> None:
        self.path, self.index = path, index
        try:
            with open(path, "rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                self.indexed = summary is not None and bool(summary.chunk_indexes)
                self.metadata = (
                    [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
                    if self.indexed
                    else []
                )
                self.attachments = (
                    [(a.name, a.media_type, len(a.data)) for a in reader.iter_attachments()]
                    if self.indexed
                    else []
                )
        except NotMcap as exc:
            raise LogError(f"{path}: {exc}") from None
        except (McapError, OSError, ValueError, EOFError, IndexError) as exc:
            if isinstance(exc, OSError) and not path.exists():
                raise LogError(f"{path}: no such file") from None
            self.indexed = False
        self.scan_end: ScanEnd | None = None
        if not self.indexed:
            self._scan_extras()

    def _scan_extras(self) -> None:
        end = ScanEnd()
        self.metadata, self.attachments = [], []
        try:
            with open(self.path, "rb") as f:
                for r in scan(f, end):
                    if isinstance(r, Metadata):
                        self.metadata.append((r.name, dict(r.metadata)))
                    elif isinstance(r, Attachment):
                        self.attachments.append((r.name, r.media_type, len(r.data)))
        except NotMcap as exc:
            raise LogError(f"{self.path}: {exc}") from None
        except OSError as exc:
            raise LogError(f"{self.path}: {exc.strerror or exc}") from None
        self.scan_end = end

    def time_range(self) -> tuple[int, int]:
        """(first, last) log time of the file's messages; (0, -1) when it has none."""
        if self.indexed:
            with open(self.path, "rb") as f:
                summary = make_reader(f).get_summary()
            stats = summary.statistics if summary else None
            if stats is not None and stats.message_count:
                return stats.message_start_time, stats.message_end_time
        first, last = 0, -1
        for m in self.messages():
            first = m.log_time_ns if last < 0 else min(first, m.log_time_ns)
            last = max(last, m.log_time_ns)
        return first, last

    def attachment_data(self) -> Iterator[Attachment]:
        with open(self.path, "rb") as f:
            if self.indexed:
                yield from make_reader(f).iter_attachments()
            else:
                yield from (r for r in scan(f) if isinstance(r, Attachment))

    def messages(
        self, topics: set[str] | None = None, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[LogMessage]:
        with open(self.path, "rb") as f:
            if self.indexed:
                reader = make_reader(f)
                channels: dict[int, ChannelInfo] = {}
                for schema, ch, msg in reader.iter_messages(
                    topics=list(topics) if topics is not None else None,
                    log_time_order=True,
                    starting_at=start_ns,
                    ending_before=end_ns,
                ):
                    info = channels.get(ch.id)
                    if info is None:
                        info = channels[ch.id] = _channel(ch, schema)
                    yield LogMessage(
                        info, msg.log_time, msg.publish_time, msg.sequence, msg.data, self.index
                    )
            else:
                yield from _reordered(self._scanned(f, topics, start_ns, end_ns))

    def _scanned(self, f, topics, start_ns, end_ns) -> Iterator[LogMessage]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, ChannelInfo] = {}
        for r in scan(f):
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = _channel(r, schemas.get(r.schema_id))
            elif isinstance(r, Message):
                info = channels.get(r.channel_id)
                if info is None or (topics is not None and info.topic not in topics):
                    continue
                if (start_ns is not None and r.log_time < start_ns) or (
                    end_ns is not None and r.log_time >= end_ns
                ):
                    continue
                yield LogMessage(info, r.log_time, r.publish_time, r.sequence, r.data, self.index)


def _reordered(messages: Iterable[LogMessage]) -> Iterator[LogMessage]:
    heap: list[tuple[int, int, LogMessage]] = []
    for n, m in enumerate(messages):
        heapq.heappush(heap, (m.log_time_ns, n, m))
        if len(heap) > _REORDER_WINDOW:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


def expand(paths: Iterable[str | Path]) -> list[Path]:
    """Files and dive folders -> the MCAP files, folders' parts in order."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            # a 0-byte part is a logger killed as it opened the file: nothing to read
            parts = sorted(
                q
                for q in p.glob("*.mcap")
                if not q.name.endswith(".recovered.mcap") and q.stat().st_size > 0
            )
            if not parts:
                dives = sorted(q.name for q in p.iterdir() if q.is_dir() and any(q.glob("*.mcap")))
                if dives:
                    raise LogError(
                        f"{p} holds several dives ({', '.join(dives[-5:])}): give one "
                        "dive folder or its files"
                    )
                raise LogError(f"{p}: no .mcap files in this folder")
            out.extend(parts)
        elif p.exists():
            out.append(p)
        else:
            raise LogError(f"{p}: no such file or folder")
    if not out:
        raise LogError("no log files given")
    return out


class DiveLog:
    """Several parts read as one log (messages merged by log_time)."""

    def __init__(self, paths: Iterable[str | Path]) -> None:
        self.parts = [LogPart(p, i) for i, p in enumerate(expand(paths))]

    def messages(
        self, topics: set[str] | None = None, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[LogMessage]:
        streams = [p.messages(topics, start_ns, end_ns) for p in self.parts]
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def time_range(self) -> tuple[int, int]:
        ranges = [r for r in (p.time_range() for p in self.parts) if r[1] >= r[0]]
        if not ranges:
            raise LogError("the log has no messages")
        return min(r[0] for r in ranges), max(r[1] for r in ranges)

    def channels(self) -> dict[str, ChannelInfo]:
        """Channels by topic, from a pass over the summaries (or a scan)."""
        out: dict[str, ChannelInfo] = {}
        for part in self.parts:
            with open(part.path, "rb") as f:
                if part.indexed:
                    summary = make_reader(f).get_summary()
                    assert summary is not None
                    for ch in summary.channels.values():
                        out.setdefault(ch.topic, _channel(ch, summary.schemas.get(ch.schema_id)))
                else:
                    schemas: dict[int, Schema] = {}
                    for r in scan(f):
                        if isinstance(r, Schema):
                            schemas[r.id] = r
                        elif isinstance(r, Channel):
                            out.setdefault(r.topic, _channel(r, schemas.get(r.schema_id)))
        return out

    def metadata(self) -> list[tuple[str, str, dict[str, str]]]:
        return [(p.path.name, name, data) for p in self.parts for name, data in p.metadata]
