"""The launcher's short memory of the bus: what a restarted logger missed while it was down.

The launcher outlives every component it supervises, so it keeps the last ``keep_s`` seconds
of samples on ``seapick/<vehicle>/**`` (video left out: megabytes a second, and a camera frame
is replaced by the next one anyway) and answers ``launcher/history`` with them, one
``HistorySample`` reply each. A restarted logger asks for what came after the last sample it
had flushed and writes those with the times the launcher received them (docs/logging.md).

What one request costs is bounded by design: a request is at most ``MAX_REQUEST_BYTES``; an
answer at most ``HistoryRequest.max_samples`` (<= ``HISTORY_MAX_SAMPLES``) samples and
``max_bytes`` (<= ``HISTORY_MAX_BYTES``) of payloads, cut with ``more = true`` on its last
reply (``fetch`` asks on from there); the time it spans is at most ``keep_s``. Zenoh's thread
only checks a request; one worker thread answers, at most ``MAX_PENDING`` requests wait for
it and more are refused at once ("busy"), so oversized or many requests never stall the
launcher's session or its history.
"""

from __future__ import annotations

import bisect
import functools
import itertools
import logging
import queue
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
from shared.messages.core import HISTORY_MAX_BYTES, HISTORY_MAX_SAMPLES
from shared.runtime.logtime import LogTime
from shared.topics import CLOCK, TOPICS, full_key, topic

log = logging.getLogger("seapick.launch")
HISTORY = topic("launcher/history")
NS = 1_000_000_000
MAX_REQUEST_BYTES = 1024  # B: a HistoryRequest is < 150 B of JSON
MAX_PENDING = 4  # requests waiting for the worker; more are refused as busy
FETCH_MAX_PAGES = 64  # fetch asks on at most this often (64 x 5,000 samples)


class Kept(NamedTuple):
    log_time_ns: int
    key: str
    encoding: str
    payload: bytes


class Page(NamedTuple):
    """One answer: the samples, and whether it was cut (more are kept after the last)."""

    items: list[Kept]
    more: bool


class RecentSamples:
    """Pure: samples in arrival order, at most ``keep_s`` old and ``max_bytes`` in all.

    Log times are kept strictly increasing (a sample stamped at or before the previous one, as
    after a wall clock step back, gets the previous + 1 ns), so a time range is found by
    bisection and an answer cut after a sample goes on exactly after it.
    """

    def __init__(self, keep_s: float, max_bytes: int) -> None:
        if keep_s <= 0 or max_bytes <= 0:
            raise ValueError("keep_s and max_bytes must be > 0")
        self.keep_ns, self.max_bytes = int(keep_s * NS), max_bytes
        self._items: deque[Kept] = deque()
        self.bytes = 0
        self._lock = threading.Lock()

    def add(self, item: Kept) -> None:
        with self._lock:
            items = self._items
            if items and item.log_time_ns <= items[-1].log_time_ns:
                item = item._replace(log_time_ns=items[-1].log_time_ns + 1)
            items.append(item)
            self.bytes += len(item.payload)
            horizon = item.log_time_ns - self.keep_ns
            while items and (items[0].log_time_ns < horizon or self.bytes > self.max_bytes):
                self.bytes -= len(items.popleft().payload)

    def page(
        self,
        since_ns: int,
        until_ns: int = 0,
        max_samples: int = HISTORY_MAX_SAMPLES,
        max_bytes: int = HISTORY_MAX_BYTES,
    ) -> Page:
        """What arrived after ``since_ns`` and up to ``until_ns`` (0: up to now), at most
        ``max_samples`` samples and ``max_bytes`` of payloads (always at least one sample)."""
        last = until_ns or (1 << 63)
        out: list[Kept] = []
        size = 0
        with self._lock:  # bounded work: a bisection and at most max_samples + 1 steps
            items = self._items
            first = bisect.bisect_right(items, since_ns, key=lambda k: k.log_time_ns)
            for k in itertools.islice(items, first, None):
                if k.log_time_ns > last:
                    return Page(out, False)
                if out and (len(out) >= max_samples or size + len(k.payload) > max_bytes):
                    return Page(out, True)
                out.append(k)
                size += len(k.payload)
        return Page(out, False)

    def between(self, since_ns: int, until_ns: int = 0) -> list[Kept]:
        """Every sample after ``since_ns`` and up to ``until_ns`` (0: up to now), uncapped."""
        return self.page(since_ns, until_ns, max_samples=1 << 62, max_bytes=1 << 62).items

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
    expressions) and answers ``launcher/history`` (checked on Zenoh's thread, answered on
    one worker thread)."""

    def __init__(
        self,
        session: zenoh.Session,
        vehicle: str,
        keep_s: float,
        max_bytes: int,
        left_out: Sequence[str] = (),
        lockstep_epoch_ns: int = 0,
    ) -> None:
        self.recent = RecentSamples(keep_s, max_bytes)
        self._encoding = zenoh.Encoding(encoding_of(HistorySample))
        self._error_encoding = zenoh.Encoding(encoding_of(CommandError))
        self.key = full_key(vehicle, HISTORY.key)
        self._left_out = [zenoh.KeyExpr(self.key), *(zenoh.KeyExpr(k) for k in left_out)]
        self._keeps: dict[str, bool] = {}
        self.log_time = LogTime(lockstep_epoch_ns)  # in lockstep: sim time, as the logger's
        self._clock_key = full_key(vehicle, CLOCK.key)
        self.served = self.refused = self.busy = self.cut = 0
        self._pending: queue.Queue[tuple[zenoh.Query, HistoryRequest] | None] = queue.Queue(
            MAX_PENDING
        )
        self._worker = threading.Thread(target=self._answer_loop, name="history", daemon=True)
        self._worker.start()
        self._sub = session.declare_subscriber(f"seapick/{vehicle}/**", self._on_sample)
        self._queryable = session.declare_queryable(self.key, self._on_query)

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: keep only
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        if key == self._clock_key:
            self.log_time.on_clock(sample.payload.to_bytes())
        keep = self._keeps.get(key)
        if keep is None:  # once per key: the bus has a few hundred at most
            ke = zenoh.KeyExpr(key)
            left_out = is_video(key) or any(x.includes(ke) for x in self._left_out)
            keep = self._keeps[key] = not left_out
        if keep:
            data = sample.payload.to_bytes()
            try:
                data.decode("utf-8")
            except UnicodeDecodeError:
                return  # not a seapick message (they are JSON): not kept for a logger
            log_time = self.log_time.of_sample(sample)
            self.recent.add(Kept(log_time, key, str(sample.encoding), data))

    def _refuse(self, query: zenoh.Query, code: str, reason: str) -> None:
        error = CommandError(code=code, reason=f"launcher/history: {reason}")
        query.reply_err(encode(error), encoding=self._error_encoding)

    def _on_query(self, query: zenoh.Query) -> None:  # Zenoh's thread: check, hand over
        payload = query.payload
        size = len(payload) if payload is not None else 0
        if size > MAX_REQUEST_BYTES:  # never decoded: a request is a few fields
            self.refused += 1
            self._refuse(query, "invalid", f"request of {size} B, at most {MAX_REQUEST_BYTES} B")
            return
        try:
            check_schema(query.encoding, HistoryRequest)  # as the bus does for every command
            req = decode(payload.to_bytes() if payload is not None else b"", HistoryRequest)
        except DecodeError as exc:
            self.refused += 1
            self._refuse(query, "invalid", str(exc))
            return
        if req.until_ns and req.until_ns < req.since_ns:  # decodes, but asks for nothing
            self.refused += 1
            self._refuse(
                query, "rejected", f"until_ns {req.until_ns} is before since_ns {req.since_ns}"
            )
            return
        try:
            self._pending.put_nowait((query, req))
        except queue.Full:
            self.busy += 1
            self._refuse(
                query, "unavailable", f"busy answering {MAX_PENDING} requests: ask again later"
            )

    def _answer_loop(self) -> None:
        while (job := self._pending.get()) is not None:
            query, req = job
            try:
                self._answer(query, req)
            except Exception:  # a session closing under us: nobody to answer
                log.debug("history answer failed", exc_info=True)
            del job, query  # the query's last reference: Zenoh ends it (the final reply)

    def _answer(self, query: zenoh.Query, req: HistoryRequest) -> None:
        items, more = self.recent.page(req.since_ns, req.until_ns, req.max_samples, req.max_bytes)
        for i, k in enumerate(items):
            reply = HistorySample(
                stamp_ns=time.time_ns(),
                key=k.key,
                encoding=k.encoding,
                payload=k.payload.decode("utf-8"),  # checked when kept
                log_time_ns=k.log_time_ns,
                more=more and i == len(items) - 1,
            )
            query.reply(self.key, encode(reply), encoding=self._encoding)
        self.served += 1
        self.cut += more
        if not items:  # a query with no reply would look like no launcher at all
            self._refuse(query, "rejected", f"nothing kept after {req.since_ns}")
            return
        log.info(
            "history: %d samples since %d to a restarted logger%s",
            len(items),
            req.since_ns,
            " (cut: it asks on)" if more else "",
        )

    def close(self) -> None:
        for entity in (self._queryable, self._sub):
            try:
                entity.undeclare()
            except Exception:  # closing at shutdown: the session may be gone already
                log.debug("history undeclare failed", exc_info=True)
        while True:  # the worker ends after what it is answering (the session may be gone)
            try:
                self._pending.get_nowait()
            except queue.Empty:
                break
        self._pending.put(None)
        self._worker.join(2.0)


def fetch(
    session: zenoh.Session,
    vehicle: str,
    since_ns: int,
    timeout_s: float = 5.0,
    max_samples: int = HISTORY_MAX_SAMPLES,
    max_pages: int = FETCH_MAX_PAGES,
) -> list[HistorySample]:
    """The kept samples after ``since_ns`` as ``HistorySample``s (empty when none are kept or
    no launcher answers), asking on while an answer says ``more`` (at most ``max_pages``
    answers of ``max_samples``, ``timeout_s`` each); raises ValueError when the launcher
    refuses a request."""
    out: list[HistorySample] = []
    for _ in range(max_pages):
        page = _fetch_page(session, vehicle, since_ns, timeout_s, max_samples)
        out.extend(page)
        if not page or not page[-1].more:
            break
        since_ns = page[-1].log_time_ns
    return out


def _fetch_page(
    session: zenoh.Session, vehicle: str, since_ns: int, timeout_s: float, max_samples: int
) -> list[HistorySample]:
    req = HistoryRequest(stamp_ns=time.time_ns(), since_ns=since_ns, max_samples=max_samples)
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
