"""Send fuzz payloads to one command key as raw Zenoh queries and classify every answer.

A window of queries is kept in flight (``window``); each answer is one of:

- ``accepted``: an ok reply that decodes as the key's reply type;
- ``invalid`` / ``rejected`` / ``refused_timeout``: an error reply carrying a ``CommandError``
  with a reason (``refused_timeout``: the service itself gave up, e.g. an unknown autopilot
  parameter, and said so);
and the failures: ``timeout`` (no answer in time: a hang), ``no_reply`` (nobody answered),
``internal`` (a handler raised: a crash caught by the bus), ``bad_reply`` (an ok reply that
is not the reply type, an error reply that is not a ``CommandError``, an empty reason), and
``oracle`` (``invalid`` for bytes that decode, or anything but ``invalid`` for bytes that do not).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from shared.bus import Bus
from shared.messages import CommandError, DecodeError, decode
from shared.topics import Topic, full_key
from tests.deploy.fuzzgen import Payload, expect_invalid

OK_CLASSES = ("accepted", "invalid", "rejected", "refused_timeout")
FAIL_CLASSES = ("timeout", "no_reply", "internal", "bad_reply", "oracle")


@dataclass
class KeyResult:
    key: str
    sent: int = 0
    classes: Counter[str] = field(default_factory=Counter)
    by_category: Counter[tuple[str, str]] = field(default_factory=Counter)
    examples: dict[str, str] = field(default_factory=dict)  # first of each failure class
    reasons: Counter[str] = field(default_factory=Counter)  # rejection reasons (trimmed)
    foreign_encoding_accepted: int = 0
    seconds: float = 0.0
    restarts: int = 0

    @property
    def failures(self) -> int:
        return sum(self.classes[c] for c in FAIL_CLASSES) + self.restarts

    @property
    def rate(self) -> float:
        return self.sent / self.seconds if self.seconds else 0.0

    def add(self, cls: str, category: str, note: str) -> None:
        self.classes[cls] += 1
        self.by_category[(category, cls)] += 1
        if cls in ("rejected", "refused_timeout"):
            self.reasons[note[:60]] += 1
        if cls in FAIL_CLASSES and cls not in self.examples:
            self.examples[cls] = f"[{category}] {note}"[:400]


def classify(topic: Topic, payload: Payload, reply: zenoh.Reply | None) -> tuple[str, str]:
    """The class of one answer (see the module doc) and a note for the report."""
    invalid_expected = expect_invalid(payload.data, topic.type, payload.encoding)
    if reply is None:
        return "no_reply", "no service answered"
    assert topic.reply is not None
    if reply.ok is not None:
        try:
            decode(reply.ok.payload.to_bytes(), topic.reply)
        except DecodeError as exc:
            return "bad_reply", f"ok reply is not {topic.reply.__name__}: {exc}"
        if invalid_expected:
            return "oracle", f"accepted bytes the codec refuses: {payload.data[:80]!r}"
        return "accepted", ""
    raw = reply.err.payload.to_bytes()
    try:
        err = decode(raw, CommandError)
    except DecodeError:
        text = raw.decode("utf-8", "replace")
        if "timeout" in text.lower():
            return "timeout", f"no answer: {text}"
        return "bad_reply", f"error reply is not a CommandError: {text[:120]}"
    if not err.reason.strip():
        return "bad_reply", f"error reply with an empty reason (code {err.code})"
    if err.code == "internal":
        return "internal", err.reason
    if (err.code == "invalid") != invalid_expected:
        return "oracle", f"{err.code} ({err.reason}) for {payload.data[:80]!r}"
    if err.code == "invalid":
        return "invalid", err.reason
    if err.code == "timeout":
        return "refused_timeout", err.reason
    return "rejected", err.reason


class Fuzzer:
    """Raw Zenoh queries from one session (a client of the stack's router)."""

    def __init__(self, endpoint: str, vehicle: str, window: int = 16, timeout_s: float = 20.0):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.vehicle, self.window, self.timeout_s = vehicle, window, timeout_s

    def close(self) -> None:
        self.session.close()

    def key_of(self, topic: Topic, params: dict[str, str]) -> str:
        return full_key(self.vehicle, topic.relative(**{p: params[p] for p in topic.params}))

    def run(
        self,
        topic: Topic,
        params: dict[str, str],
        payloads: Iterable[Payload],
        settle: Callable[[], Any] | None = None,
        result: KeyResult | None = None,
    ) -> KeyResult:
        """Send every payload (``window`` in flight), call ``settle`` (ends long motions the
        valid ones started), then wait for the last answers."""
        key = self.key_of(topic, params)
        result = result or KeyResult(topic.key)
        slots = threading.Semaphore(self.window)
        lock = threading.Lock()
        outstanding = [0]
        idle = threading.Event()
        idle.set()
        start = time.monotonic()

        def send(payload: Payload) -> None:
            first: list[zenoh.Reply] = []

            def on_reply(reply: zenoh.Reply) -> None:
                if not first:
                    first.append(reply)

            def on_done() -> None:
                cls, note = classify(topic, payload, first[0] if first else None)
                with lock:
                    result.add(cls, payload.category, note)
                    if (
                        cls == "accepted"
                        and payload.category == "wrong_encoding"
                        and payload.encoding != ""
                    ):
                        result.foreign_encoding_accepted += 1
                    outstanding[0] -= 1
                    if outstanding[0] == 0:
                        idle.set()
                slots.release()

            slots.acquire()
            with lock:
                outstanding[0] += 1
                result.sent += 1
                idle.clear()
            kw: dict[str, Any] = {"payload": payload.data}
            if payload.encoding:
                kw["encoding"] = zenoh.Encoding(payload.encoding)
            self.session.get(
                key,
                zenoh.handlers.Callback(on_reply, on_done),
                timeout=self.timeout_s,
                **kw,
            )

        for p in payloads:
            send(p)
        deadline = time.monotonic() + self.timeout_s + 10.0
        while not idle.wait(1.0) and time.monotonic() < deadline:
            if settle is not None:  # a long valid motion still runs: end it (it then answers)
                settle()
        result.seconds += time.monotonic() - start
        with lock:
            if outstanding[0]:
                result.classes["timeout"] += outstanding[0]
                result.examples.setdefault("timeout", f"{outstanding[0]} queries never finished")
        return result


def run_typed(
    bus: Bus, topic: Topic, params: dict[str, str], requests: Iterable[Any], result: KeyResult
) -> None:
    """Typed requests with hostile values through ``Bus.request`` (what a careless client
    sends): each must end in a ``CommandFailed`` with a reason or a reply of the right type."""
    from shared.bus import CommandFailed, CommandTimeout, CommandUnavailable
    from shared.messages import encode

    p = {k: params[k] for k in topic.params}
    for req in requests:
        result.sent += 1
        payload = Payload("typed_bus", encode(req), "")
        invalid_expected = expect_invalid(payload.data, topic.type, payload.encoding)
        try:
            bus.request(topic, req, timeout=10.0, **p)
        except CommandUnavailable as exc:
            result.add("no_reply", "typed_bus", exc.reason)
        except CommandTimeout as exc:
            hung = exc.reason.startswith("no answer")  # the bus gave up, not the service
            result.add("timeout" if hung else "refused_timeout", "typed_bus", exc.reason)
        except CommandFailed as exc:
            code = type(exc).code
            if not exc.reason.strip():
                result.add("bad_reply", "typed_bus", "empty reason")
            elif code == "internal":
                result.add("internal", "typed_bus", exc.reason)
            elif (code == "invalid") != invalid_expected:
                result.add("oracle", "typed_bus", f"{code}: {exc.reason} for {payload.data[:80]!r}")
            else:
                result.add("invalid" if code == "invalid" else "rejected", "typed_bus", exc.reason)
        else:
            if invalid_expected:
                result.add("oracle", "typed_bus", f"accepted {payload.data[:80]!r}")
            else:
                result.add("accepted", "typed_bus", "")
