"""The launcher's short memory of the bus: what a restarted logger missed while it was down.

The launcher outlives every component it supervises, so it keeps the last ``keep_s`` seconds
of samples on ``seapick/<vehicle>/**`` (video left out: megabytes a second, and a camera frame
is replaced by the next one anyway) and answers ``launcher/history`` with them, one
``HistorySample`` reply each. A restarted logger asks for what came after the last sample it
had flushed and writes those with the times the launcher received them (docs/logger.md).
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import NamedTuple

import zenoh

from shared.bus import check_schema
from shared.messages import (
    CommandError,
    DecodeError,
    HistoryRequest,
    HistorySample,
    decode,
    encode,
    encoding_of,
)
from shared.topics import TOPICS, full_key, topic

log = logging.getLogger("seapick.launch")
HISTORY = topic("launcher/history")
NS = 1_000_000_000


class Kept(NamedTuple):
    log_time_ns: int
    key: str
    encoding: str
    payload: bytes


class RecentSamples:
    """Pure: samples in arrival order, at most ``keep_s`` old and ``max_bytes`` in all."""

    def __init__(self, keep_s: float, max_bytes: int) -> None:
        if keep_s <= 0 or max_bytes <= 0:
            raise ValueError("keep_s and max_bytes must be > 0")
        self.keep_ns, self.max_bytes = int(keep_s * NS), max_bytes
        self._items: deque[Kept] = deque()
        self.bytes = 0
        self._lock = threading.Lock()

    def add(self, item: Kept) -> None:
        with self._lock:
            self._items.append(item)
            self.bytes += len(item.payload)
            horizon = item.log_time_ns - self.keep_ns
            items = self._items
            while items and (items[0].log_time_ns < horizon or self.bytes > self.max_bytes):
                self.bytes -= len(items.popleft().payload)

    def between(self, since_ns: int, until_ns: int = 0) -> list[Kept]:
        """What arrived after ``since_ns`` and up to ``until_ns`` (0: up to now)."""
        with self._lock:
            items = list(self._items)
        last = until_ns or (1 << 63)
        return [k for k in items if since_ns < k.log_time_ns <= last]

    def __len__(self) -> int:
        return len(self._items)


_VIDEO = [zenoh.KeyExpr(f"seapick/*/{t.pattern()}") for t in TOPICS if t.qos == "video"]


@functools.lru_cache(maxsize=4096)
def is_video(key: str) -> bool:
    """A video key (never kept in the history); decided once per key."""
    ke = zenoh.KeyExpr(key)
    return any(v.includes(ke) for v in _VIDEO)


class HistoryServer:
    """Keeps what comes on ``seapick/<vehicle>/**`` (but video and ``left_out`` key
    expressions) and answers ``launcher/history``."""

    def __init__(
        self,
        session: zenoh.Session,
        vehicle: str,
        keep_s: float,
        max_bytes: int,
        left_out: Sequence[str] = (),
    ) -> None:
        self.recent = RecentSamples(keep_s, max_bytes)
        self._encoding = zenoh.Encoding(encoding_of(HistorySample))
        self.key = full_key(vehicle, HISTORY.key)
        self._left_out = [zenoh.KeyExpr(self.key), *(zenoh.KeyExpr(k) for k in left_out)]
        self._keeps: dict[str, bool] = {}
        self.served = self.refused = 0
        self._sub = session.declare_subscriber(f"seapick/{vehicle}/**", self._on_sample)
        self._queryable = session.declare_queryable(self.key, self._on_query)

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: keep only
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        keep = self._keeps.get(key)
        if keep is None:  # once per key: the bus has a few hundred at most
            ke = zenoh.KeyExpr(key)
            left_out = is_video(key) or any(x.includes(ke) for x in self._left_out)
            keep = self._keeps[key] = not left_out
        if keep:
            item = Kept(time.time_ns(), key, str(sample.encoding), sample.payload.to_bytes())
            self.recent.add(item)

    def _on_query(self, query: zenoh.Query) -> None:
        try:
            raw = query.payload.to_bytes() if query.payload is not None else b""
            check_schema(query.encoding, HistoryRequest)  # as the bus does for every command
            req = decode(raw, HistoryRequest)
        except DecodeError as exc:
            self.refused += 1
            error = CommandError(code="invalid", reason=f"launcher/history: {exc}")
            query.reply_err(encode(error), encoding=zenoh.Encoding(encoding_of(CommandError)))
            return
        sent = 0
        for k in self.recent.between(req.since_ns, req.until_ns):
            try:
                text = k.payload.decode("utf-8")
            except UnicodeDecodeError:
                continue  # not a seapick message (they are JSON): not kept for a logger
            reply = HistorySample(
                stamp_ns=time.time_ns(),
                key=k.key,
                encoding=k.encoding,
                payload=text,
                log_time_ns=k.log_time_ns,
            )
            query.reply(self.key, encode(reply), encoding=self._encoding)
            sent += 1
        self.served += 1
        if not sent:  # a query with no reply would look like no launcher at all
            error = CommandError(
                code="rejected", reason=f"launcher/history: nothing kept after {req.since_ns}"
            )
            query.reply_err(encode(error), encoding=zenoh.Encoding(encoding_of(CommandError)))
            return
        log.info("history: %d samples since %d to a restarted logger", sent, req.since_ns)

    def close(self) -> None:
        for entity in (self._queryable, self._sub):
            try:
                entity.undeclare()
            except Exception:  # closing at shutdown: the session may be gone already
                log.debug("history undeclare failed", exc_info=True)


def fetch(session: zenoh.Session, vehicle: str, since_ns: int, timeout_s: float = 5.0) -> list:
    """The kept samples after ``since_ns`` as ``HistorySample``s (empty when none are kept or
    no launcher answers); raises ValueError when the launcher refuses the request."""
    req = HistoryRequest(stamp_ns=time.time_ns(), since_ns=since_ns)
    out: list[HistorySample] = []
    replies = session.get(
        full_key(vehicle, HISTORY.key),
        payload=encode(req),
        encoding=zenoh.Encoding(encoding_of(HistoryRequest)),
        timeout=timeout_s,
        # every reply carries the history key: the default (latest per key) would keep one
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    for reply in replies:
        if reply.ok is None:
            err = decode(reply.err.payload.to_bytes(), CommandError)
            if err.code == "rejected":  # nothing kept in that time
                return out
            raise ValueError(err.reason)
        try:
            out.append(decode(reply.ok.payload.to_bytes(), HistorySample))
        except DecodeError as exc:
            log.warning("a bad history reply: %s", exc)
    return out
