"""The bus: typed publish/subscribe and request/reply over zenoh-python 1.x.

Threading model. Zenoh calls subscriber and queryable callbacks on its own threads. A Bus made
with an asyncio ``loop`` (every service's is: see shared/runtime/service.py) decodes the payload
on Zenoh's thread, then hands the typed message to that loop with ``call_soon_threadsafe``: all
service code runs on the service's one loop thread, so it never blocks Zenoh and never races
itself. ``latest=True`` subscriptions coalesce: if the loop is behind, only the newest sample
waits (for video). A Bus without a loop (CLI tools, tests) calls back on Zenoh's thread.

A payload that fails to decode or validate is dropped, counted (``bus.dropped``) and logged at
most every few seconds per key, with the key, the expected type and the reason.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import inspect
import logging
import threading
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import zenoh

from shared.bus.errors import (
    BY_CODE,
    CommandFailed,
    CommandInvalid,
    CommandTimeout,
    CommandUnavailable,
    Reject,
)
from shared.bus.join import FirstPublications, Latch, Newest
from shared.bus.qos import QOS
from shared.bus.ratelimit import RateLimitedLog
from shared.bus.zenoh_config import ZenohSettings
from shared.messages import CommandError, DecodeError, decode, encode, encoding_of
from shared.topics import Topic, alive_key, full_key

T = TypeVar("T")
log = logging.getLogger("seapick.bus")

Handler = Callable[[Any], Any]
_RETRY_S = 0.05
LATCH_QUERY_S = 10.0  # s: a joiner's query for the latched samples (answered in ms)


@functools.cache
def _encoding(msg_type: type) -> zenoh.Encoding:
    return zenoh.Encoding(encoding_of(msg_type))


def check_schema(encoding: zenoh.Encoding | None, msg_type: type) -> None:
    """A request whose encoding names another schema is refused (valid JSON of the wrong type
    must not be read as this one); a plain encoding (``zenoh/bytes``, ``application/json``,
    as tools like ``z_get`` send) is decoded as the key's type."""
    if encoding is None:
        return
    text = str(encoding)
    base, _, schema = text.partition(";")
    if schema and base == "application/json" and schema != msg_type.__schema__:
        raise DecodeError(f"request encoded as {schema}, this key takes {msg_type.__schema__}")


def _reply_stamp(reply: zenoh.Reply) -> bytes | None:
    """The replier's lockstep step: the attachment of an ok reply, ``origin`` of an error."""
    if reply.ok is not None:
        attachment = reply.ok.attachment
        return attachment.to_bytes() if attachment is not None else None
    try:
        origin = decode(reply.err.payload.to_bytes(), CommandError).origin
        return bytes.fromhex(origin) if origin else None
    except (DecodeError, ValueError):
        return None


def _on_latched(sub: Subscription, reply: zenoh.Reply) -> None:  # Zenoh's thread
    if reply.ok is not None and not sub.bus._closed:
        sub._on_sample(reply.ok)


@dataclass(frozen=True, slots=True)
class _Call:
    """One command being answered; replies carry the queryable's own key."""

    query: zenoh.Query
    topic: Topic
    key: str


class Subscription:
    """A live subscription; ``received`` and ``dropped`` count its samples. ``caught_up`` is
    set once a latched topic's publishers have answered with what they published before."""

    def __init__(
        self,
        bus: Bus,
        topic: Topic,
        key: str,
        callback: Callable[..., Any],
        with_key: bool,
        latest: bool,
        gated: bool = True,
    ) -> None:
        self.bus, self.topic, self.key = bus, topic, key
        self._callback, self._with_key, self._latest = callback, with_key, latest
        self._gated = gated
        self.received = 0
        self.dropped = 0
        self.caught_up = threading.Event()
        self._pending: tuple[Any, str] | None = None
        self._lock = threading.Lock()
        self._zenoh: Any = None
        self._querier: Any = None
        # a latched topic: live samples and the latch's replies, each passed once
        self.newest: Newest | None = Newest() if topic.latched else None

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread
        key = str(sample.key_expr)
        if self.newest is not None and not self.newest.admit(key, sample.timestamp):
            return
        try:
            msg = decode(sample.payload.to_bytes(), self.topic.type)
        except DecodeError as exc:
            self.dropped += 1
            self.bus._dropped(key, self.topic, str(exc))
            return
        self.received += 1
        loop = self.bus.loop
        gate = self.bus.gate
        if gate is not None and self._gated:  # lockstep: at the step it belongs to
            attachment = sample.attachment
            gate.submit(
                attachment.to_bytes() if attachment is not None else None,
                self._deliver,
                msg,
                key,
                key=key,
            )
        elif loop is None:
            self._deliver(msg, key)
        elif self._latest:
            with self._lock:
                scheduled = self._pending is not None
                self._pending = (msg, key)
            if not scheduled:
                self.bus._call_soon(self._deliver_latest)
        else:
            self.bus._call_soon(self._deliver, msg, key)

    def _deliver_latest(self) -> None:
        with self._lock:
            item, self._pending = self._pending, None
        if item is not None:
            self._deliver(*item)

    def _deliver(self, msg: Any, key: str) -> None:
        if self.bus._closed:  # a delivery queued before close(): nothing may run after it
            return
        try:
            result = self._callback(msg, key) if self._with_key else self._callback(msg)
            if inspect.isawaitable(result):
                self.bus._spawn(result)
        except Exception:  # a handler bug must not kill Zenoh's thread or the loop
            self.bus.errors += 1
            log.exception("handler for %s failed", key)

    def close(self) -> None:
        if self._zenoh is not None:
            self._zenoh.undeclare()
            self._zenoh = None
        if self._querier is not None:
            self._querier.undeclare()
            self._querier = None


class Bus:
    """One service's connection to the seapick network of one vehicle."""

    def __init__(
        self,
        session: zenoh.Session,
        vehicle: str,
        service: str,
        loop: asyncio.AbstractEventLoop | None = None,
        owns_session: bool = True,
    ) -> None:
        self.session, self.vehicle, self.service, self.loop = session, vehicle, service, loop
        self._owns = owns_session
        self._publishers: dict[str | tuple[object, ...], zenoh.Publisher] = {}
        self._subs: list[Subscription] = []
        self._queryables: list[Any] = []
        self._tasks: set[asyncio.Future[Any]] = set()
        self._token: Any = None
        self._lockstep_token: Any = None
        self.dropped: Counter[str] = Counter()
        self.published: Counter[str] = Counter()
        self.commands: Counter[str] = Counter()
        self.errors = 0
        self._ratelog = RateLimitedLog(log)
        self._closed = False
        self._first = FirstPublications()  # what a young session publishes is not lost
        self._latch = Latch(session)
        # lockstep sim (shared/runtime/lockstep.py): stamps what is published, holds what
        # arrives until its step; one priority for everything, so no message overtakes another
        self.gate: Any = None
        self._in_order = False  # every publication at the lockstep QoS (see publish_in_order)
        self._link_order = False  # callbacks on Zenoh's thread (see deliver_in_link_order)

    def publish_in_order(self) -> None:
        """Publish everything at the lockstep QoS from now on, without taking part: the
        lockstep clock's ticks must not overtake (at a higher priority, in the router's
        queues) what a participant published before acknowledging the tick before."""
        self._in_order = True
        self._forget_publishers()

    def enter_lockstep(self, gate: Any) -> None:
        """From now on publish and deliver by the lockstep rules of ``gate``."""
        self.gate = gate
        self._forget_publishers()

    def _forget_publishers(self) -> None:
        for pub in self._publishers.values():  # declared with per-class priorities
            pub.undeclare()
        self._publishers.clear()

    # -- life cycle ---------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        vehicle: str,
        service: str,
        settings: ZenohSettings | None = None,
        loop: asyncio.AbstractEventLoop | None = None,
    ) -> Bus:
        settings = settings or ZenohSettings.from_env()
        session = zenoh.open(settings.to_config())
        return cls(session, vehicle, service, loop)

    def declare_alive(self) -> None:
        """The liveliness token ``seapick/<vehicle>/@alive/<service>``."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(
                alive_key(self.vehicle, self.service)
            )

    def declare_lockstep(self, phase: str) -> None:
        """The token ``seapick/<vehicle>/@lockstep/<phase>/<service>``: the clock waits for
        this service's acknowledgement of every tick of ``phase`` while it is alive."""
        if self._lockstep_token is None:
            key = f"seapick/{self.vehicle}/@lockstep/{phase}/{self.service}"
            self._lockstep_token = self.session.liveliness().declare_token(key)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._first.forget()
        self._latch.close()
        for sub in self._subs:
            sub.close()
        for q in self._queryables:
            q.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        for token in (self._token, self._lockstep_token):
            if token is not None:
                token.undeclare()
        if self._owns:
            self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- keys ---------------------------------------------------------------------------
    def key(self, topic: Topic, **params: str) -> str:
        return full_key(self.vehicle, topic.relative(**params))

    def pattern(self, topic: Topic) -> str:
        return full_key(self.vehicle, topic.pattern())

    # -- publish ------------------------------------------------------------------------
    def publisher(self, topic: Topic, **params: str) -> zenoh.Publisher:
        # cached by the topic and its params: a hot publisher skips building and checking its
        # key (a regex and a format per message, measurable at 500 messages a second)
        cache_key = (topic.key, *sorted(params.items())) if params else topic.key
        pub = self._publishers.get(cache_key)
        if pub is None:
            key = self.key(topic, **params)
            qos = QOS["lockstep" if self.gate is not None or self._in_order else topic.qos]
            pub = self.session.declare_publisher(
                key,
                encoding=_encoding(topic.type),
                congestion_control=qos.congestion_control,
                priority=qos.priority,
                express=qos.express,
            )
            self._publishers[cache_key] = pub
        return pub

    def publish(self, topic: Topic, msg: Any, **params: str) -> None:
        """Publish ``msg`` on ``topic``. After close() a publication is dropped, not an error:
        a capture thread's or a queued callback's last one while the service stops."""
        if not isinstance(msg, topic.type):
            raise TypeError(f"{topic.key} carries {topic.type.__name__}, not {type(msg).__name__}")
        if self._closed:
            return
        try:
            self._publish(topic, msg, params)
        except zenoh.ZError:
            if not self._closed:  # closed by another thread between the check and the put
                raise

    def _publish(self, topic: Topic, msg: Any, params: dict[str, str]) -> None:
        pub = self.publisher(topic, **params)
        payload = encode(msg)
        extra: dict[str, Any] = {}
        if self.gate is not None:
            extra["attachment"] = self.gate.stamp(topic.key)
        if topic.latched:  # kept for late joiners, stamped so a joiner takes it once
            extra["timestamp"] = self._latch.keep(
                str(pub.key_expr), payload, _encoding(topic.type), extra.get("attachment")
            )
        if self._first.active:
            # not held in lockstep: there what a participant publishes at its start reaches
            # exactly those that started before it, in every run (held, it would depend on
            # timing)
            self._first.put(pub, payload, hold=self.gate is None, **extra)
        else:
            pub.put(payload, **extra)
        self.published[topic.key] += 1

    # -- subscribe ----------------------------------------------------------------------
    def deliver_in_link_order(self) -> None:
        """Take samples, queries and replies on Zenoh's network thread, in the order they came
        over the link (a simulation in sim time: lockstep's rule that what was published before
        a tick is delivered before it needs it). By default zenoh-python gives each callback a
        thread of its own, so a sample and the tick that followed it could reach the loop in
        either order. Only for a bus with a loop (the callbacks then just decode and hand over);
        call it before subscribing. Not on a real vehicle: there a process busy in Python would
        hold Zenoh's network thread back while it waits for the GIL."""
        self._link_order = self.loop is not None

    def _callback(self, fn: Callable[[Any], None]) -> Any:
        """Zenoh's handler for ``fn`` (see ``deliver_in_link_order``)."""
        if not self._link_order:
            return fn
        return zenoh.handlers.Callback(fn, indirect=False)

    def subscribe(
        self,
        topic: Topic,
        callback: Callable[..., Any],
        *,
        with_key: bool = False,
        latest: bool = False,
        gated: bool = True,
        **params: str,
    ) -> Subscription:
        """Call ``callback(msg)`` (or ``callback(msg, key)``) for each valid sample.

        Missing ``{params}`` of the topic match any value (``*``). The callback may be a
        coroutine function; it then runs as a task on the bus loop. ``gated=False`` (the
        clock's own ticks) delivers as samples arrive even in lockstep.
        """
        rel = topic.key
        for name in topic.params:
            rel = rel.replace("{" + name + "}", str(params.get(name, "*")))
        if any(name not in topic.params for name in params):
            raise KeyError(f"topic {topic.key} has no parameter among {sorted(params)}")
        key = full_key(self.vehicle, rel) if params or not topic.params else self.pattern(topic)
        sub = Subscription(self, topic, key, callback, with_key, latest, gated)
        sub._zenoh = self.session.declare_subscriber(key, self._callback(sub._on_sample))
        self._subs.append(sub)
        if topic.latched:  # what was published before we joined: the publishers' latches
            querier = self.session.declare_querier(
                key,
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=LATCH_QUERY_S,
            )
            sub._querier = querier
            handler = zenoh.handlers.Callback(
                lambda reply: _on_latched(sub, reply), sub.caught_up.set
            )
            # a young session does not know the queryables yet: ask once it does
            self._first.when_matching(querier, lambda: querier.get(handler), anyway=True)
        else:
            sub.caught_up.set()
        return sub

    # -- commands -----------------------------------------------------------------------
    def serve(self, topic: Topic, handler: Handler, **params: str) -> None:
        """Answer requests on a command topic with ``handler(request) -> reply``.

        The handler may be async. Raise ``Reject(reason)`` to refuse; the requester gets
        ``CommandRejected``. A request that does not decode is answered ``CommandInvalid``.
        """
        if topic.kind != "command":
            raise ValueError(f"{topic.key} is not a command topic")
        key = self.key(topic, **params)
        is_async = inspect.iscoroutinefunction(handler)

        def on_query(query: zenoh.Query) -> None:  # Zenoh's thread
            self.commands[topic.key] += 1
            call = _Call(query, topic, key)
            payload = query.payload.to_bytes() if query.payload is not None else b"{}"
            try:
                check_schema(query.encoding, topic.type)
                request = decode(payload, topic.type)
            except DecodeError as exc:
                self._dropped(key, topic, str(exc))
                self._reply_error(call, str(exc), "invalid")
                return
            gate = self.gate
            if gate is not None:
                attachment = query.attachment
                stamp = attachment.to_bytes() if attachment is not None else None
                if is_async:
                    gate.submit(
                        stamp, lambda: self._spawn(self._answer(call, handler, request)), key=key
                    )
                else:
                    gate.submit(stamp, self._answer_sync, call, handler, request, key=key)
            elif self.loop is None:
                self._answer_sync(call, handler, request)
            elif is_async:
                self._call_soon(lambda: self._spawn(self._answer(call, handler, request)))
            else:  # a plain function: no task needed, one hop onto the loop
                self._call_soon(self._answer_sync, call, handler, request)

        queryable = self.session.declare_queryable(key, self._callback(on_query), complete=True)
        self._queryables.append(queryable)

    async def _answer(self, call: _Call, handler: Handler, request: Any) -> None:
        try:
            reply = handler(request)
            if inspect.isawaitable(reply):
                reply = await reply
        except Exception as exc:
            self._reply_failure(call, exc)
        else:
            self._reply_ok(call, reply)

    def _answer_sync(self, call: _Call, handler: Handler, request: Any) -> None:
        try:
            reply = handler(request)
            if inspect.isawaitable(reply):  # a callable object returning a coroutine
                self._spawn(self._answer(call, lambda _req: reply, request))
                return
        except Exception as exc:
            self._reply_failure(call, exc)
        else:
            self._reply_ok(call, reply)

    def _reply_failure(self, call: _Call, exc: Exception) -> None:
        if isinstance(exc, Reject):
            self._reply_error(call, exc.reason, "rejected")
        elif isinstance(exc, CommandFailed):
            self._reply_error(call, exc.reason, exc.code)
        else:
            self.errors += 1
            log.error("command %s failed", call.topic.key, exc_info=exc)
            self._reply_error(call, f"internal error: {type(exc).__name__}: {exc}", "internal")

    def _reply_ok(self, call: _Call, reply: Any) -> None:
        expected = call.topic.reply
        assert expected is not None
        if not isinstance(reply, expected):
            got = type(reply).__name__
            self._reply_error(
                call, f"handler returned {got}, expected {expected.__name__}", "internal"
            )
            return
        try:
            # Answer with our own key, not the query's: a wildcard query (e.g. every camera's
            # info) then gets one reply per service instead of one consolidated reply.
            if self.gate is not None:
                call.query.reply(
                    call.key,
                    encode(reply),
                    encoding=_encoding(expected),
                    attachment=self.gate.stamp(call.key),
                )
            else:
                call.query.reply(call.key, encode(reply), encoding=_encoding(expected))
        finally:
            call.query.drop()

    def _reply_error(self, call: _Call, reason: str, code: str) -> None:
        err = CommandError(reason=reason, code=code)  # type: ignore[arg-type]
        if self.gate is not None:
            err.origin = self.gate.stamp(call.key).hex()
        try:
            call.query.reply_err(encode(err), encoding=_encoding(CommandError))
        finally:
            call.query.drop()

    def request(self, topic: Topic, request: Any, timeout: float = 2.0, **params: str) -> Any:
        """Send a command and wait for its answer (blocking). Raises a ``CommandFailed``."""
        key, payload = self._prepare(topic, request, params)
        qos = QOS["command"]
        deadline = time.monotonic() + timeout
        empty = [False]  # an attempt came back empty before its own timeout: nobody serves it
        while True:
            start = time.monotonic()
            replies = self.session.get(
                key,
                payload=payload,
                encoding=_encoding(topic.type),
                timeout=max(deadline - start, 0.01),
                congestion_control=qos.congestion_control,
                priority=qos.priority,
                express=qos.express,
            )
            for reply in replies:
                return self._parse_reply(topic, key, reply)
            if not self._retry_unavailable(key, start, deadline, timeout, empty):
                continue
            time.sleep(_RETRY_S)

    async def arequest(
        self, topic: Topic, request: Any, timeout: float = 2.0, **params: str
    ) -> Any:
        """``request`` for async code: waits on the loop, not on a thread."""
        key, payload = self._prepare(topic, request, params)
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[Any] = loop.create_future()
        start = time.monotonic()

        def settle(result: Any, exc: BaseException | None) -> None:
            if not fut.done():
                fut.set_exception(exc) if exc else fut.set_result(result)

        last_stamp: list[bytes | None] = [None]  # lockstep: the step of the newest reply

        def on_reply(reply: zenoh.Reply) -> None:  # Zenoh's thread
            try:
                value, exc = self._parse_reply(topic, key, reply), None
            except CommandFailed as failed:
                value, exc = None, failed
            gate = self.gate
            if gate is not None:  # lockstep: the answer counts at the step after the reply's
                last_stamp[0] = _reply_stamp(reply)
                gate.submit(last_stamp[0], settle, value, exc, key=key)
            else:
                loop.call_soon_threadsafe(settle, value, exc)

        deadline = start + timeout
        qos = QOS["command" if self.gate is None else "lockstep"]
        empty = [False]  # see request()

        def send() -> None:
            sent = time.monotonic()

            def after_replies() -> None:  # on the loop
                if fut.done():
                    return
                try:
                    self._retry_unavailable(key, sent, deadline, timeout, empty)
                except CommandFailed as exc:
                    settle(None, exc)
                else:  # nobody answered yet (a service starting): ask again
                    if self.gate is not None:
                        send()  # at the next step: time-stepped, not a wall-clock race
                    else:
                        loop.call_later(_RETRY_S, send)

            def on_done() -> None:  # Zenoh's thread, after the last reply
                gate = self.gate
                if gate is not None:  # after the reply it follows, at the same step
                    gate.submit(last_stamp[0], after_replies, key=key)
                elif not fut.done():
                    loop.call_soon_threadsafe(after_replies)

            if fut.done():
                return
            gate = self.gate
            self.session.get(
                key,
                zenoh.handlers.Callback(on_reply, on_done, indirect=not self._link_order),
                payload=payload,
                encoding=_encoding(topic.type),
                timeout=max(deadline - sent, 0.01),
                congestion_control=qos.congestion_control,
                priority=qos.priority,
                express=qos.express,
                attachment=gate.stamp(key) if gate is not None else None,
            )

        send()
        return await fut

    def _prepare(self, topic: Topic, request: Any, params: dict[str, str]) -> tuple[str, bytes]:
        if topic.kind != "command":
            raise ValueError(f"{topic.key} is not a command topic")
        if not isinstance(request, topic.type):
            raise TypeError(
                f"{topic.key} takes {topic.type.__name__}, not {type(request).__name__}"
            )
        return self.key(topic, **params), encode(request)

    def _parse_reply(self, topic: Topic, key: str, reply: zenoh.Reply) -> Any:
        assert topic.reply is not None
        if reply.ok is not None:
            try:
                return decode(reply.ok.payload.to_bytes(), topic.reply)
            except DecodeError as exc:
                raise CommandInvalid(key, f"bad reply: {exc}") from None
        err = reply.err
        try:
            body = decode(err.payload.to_bytes(), CommandError)
        except DecodeError:
            text = err.payload.to_bytes().decode("utf-8", "replace")
            if "timeout" in text.lower():
                raise CommandTimeout(key, "no answer in time") from None
            raise CommandFailed(key, text) from None
        raise BY_CODE.get(body.code, CommandFailed)(key, body.reason)

    @staticmethod
    def _retry_unavailable(
        key: str, start: float, deadline: float, timeout: float, empty: list[bool]
    ) -> bool:
        """After an empty answer: raise if the time is up, else True (retry: a service that
        just started may not have its queryable known to us yet). Unavailable when some
        attempt came back empty well before its own timeout (nobody serves the key; the last,
        short attempt may end late on a busy machine), a timeout when none did."""
        now = time.monotonic()
        if now - start < 0.9 * (deadline - start):
            empty[0] = True
        if now >= deadline - _RETRY_S:
            if empty[0]:
                raise CommandUnavailable(
                    key, f"no service answers this command (waited {timeout:g} s)"
                )
            raise CommandTimeout(key, f"no answer within {timeout:g} s")
        return True

    # -- internals ----------------------------------------------------------------------
    def _call_soon(self, fn: Callable[..., Any], *args: Any) -> None:
        loop = self.loop
        if loop is None or loop.is_closed():
            return
        with contextlib.suppress(RuntimeError):  # the loop closed while shutting down
            loop.call_soon_threadsafe(fn, *args)

    def _spawn(self, awaitable: Awaitable[Any]) -> None:
        task = asyncio.ensure_future(awaitable)
        self._tasks.add(task)
        task.add_done_callback(self._task_done)

    def _task_done(self, task: asyncio.Future[Any]) -> None:
        self._tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            self.errors += 1
            log.error("task failed: %r", task.exception())

    def _dropped(self, key: str, topic: Topic, reason: str) -> None:
        self.dropped[key] += 1
        self._ratelog.warning(
            key, f"dropped a sample on {key} (expected {topic.type.__schema__}): {reason}"
        )
