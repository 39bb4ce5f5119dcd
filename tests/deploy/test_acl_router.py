"""The deployed router config (deploy/zenoh/router.json5 rendered by render.sh, TLS and
user/password, keys from `seapick keys init`) run by a real Zenoh router session, checked on
every key of the topic table for each identity (issue 19, item 4): the logger identity reads
every key and writes none it may not (put, query, serve), wildcards included; the surface
does everything; the vehicle everything but drive."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh

from shared.bus import ZenohSettings
from shared.security.zenoh_security import client_settings
from shared.topics import HEALTH, TOPICS, Topic, alive_key, full_key
from tests.deploy.secured import keys_init, open_router

VEHICLE = "rov1"
STREAMS = [t for t in TOPICS if t.kind == "publish"]
COMMANDS = [t for t in TOPICS if t.kind == "command"]
# the specification, written out (shared/security/acl.py's WHO must agree): (access, op) pairs
EVERYTHING = {(a, op) for a in ("pilot", "control", "state", "query", "report")
              for op in ("publish", "ask", "serve")}  # fmt: skip
MAY = {
    "surface": EVERYTHING,
    "vehicle": {(a, op) for a, op in EVERYTHING if a != "pilot"},
    "logger": {("report", "publish"), ("query", "ask")},
}
WAIT_S = 20.0  # generous: a loaded machine, never a timing assertion
QUERY_S = 3.0
FENCE = full_key(VEHICLE, HEALTH.relative(service="fence"))  # a key every writer may put


def key(t: Topic) -> str:
    return full_key(VEHICLE, t.relative(**{p: "t1" for p in t.params}))


class Stack:
    """The router, one writer session per identity, a logger-identity reader subscribed to
    everything, and the servers: the vehicle serves every command but the pilot's, the surface
    the pilot's (each command answered ``served``; ``reject`` gets an error reply)."""

    def __init__(self, tmp_path) -> None:
        self.keys = keys_init(tmp_path / "keys", VEHICLE)
        self.router, self.tls, self.tcp = open_router(self.keys, tmp_path)
        self.sessions: list[zenoh.Session] = []
        self.writers = {i: self.client(i) for i in MAY}
        self.lock = threading.Lock()
        self.seen: list[tuple[str, bytes]] = []
        self.reader = self.client("logger")
        self.reader.declare_subscriber(f"seapick/{VEHICLE}/**", self._on_sample)
        self.served: list[str] = []
        servers = {"vehicle": self.client("vehicle"), "surface": self.client("surface")}
        for t in COMMANDS:
            server = servers["surface" if t.access == "pilot" else "vehicle"]
            server.declare_queryable(key(t), self._on_query(key(t)), complete=True)
        self.token = servers["vehicle"].liveliness().declare_token(alive_key(VEHICLE, "vehicle"))

    def client(self, identity: str) -> zenoh.Session:
        endpoint = self.tcp if identity == "vehicle" else self.tls  # as deployed
        extra = {**client_settings(self.keys, identity), "connect/timeout_ms": 5000}
        settings = ZenohSettings(mode="client", listen=(), connect=(endpoint,), extra=extra)
        session = zenoh.open(settings.to_config())
        self.sessions.append(session)
        return session

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.seen.append((str(sample.key_expr), sample.payload.to_bytes()))

    def _on_query(self, k: str):
        def answer(query: zenoh.Query) -> None:
            with self.lock:
                self.served.append(k)
            if query.payload is not None and query.payload.to_bytes() == b"reject":
                query.reply_err(b"rejected")
            else:
                query.reply(k, b"served")

        return answer

    def arrived(self, writer: zenoh.Session, keys: list[str], payload: bytes) -> set[str]:
        """Put each key, then a fence the writer may put; once the fence has come (one session's
        puts arrive in order), the keys that came through."""
        with self.lock:
            self.seen.clear()
        for k in keys:
            writer.put(k, payload)
        writer.put(FENCE, payload)
        deadline = time.monotonic() + WAIT_S
        while (FENCE, payload) not in self.seen and time.monotonic() < deadline:
            time.sleep(0.02)
        with self.lock:
            assert (FENCE, payload) in self.seen, "the fence never arrived"
            return {k for k, p in self.seen if p == payload and k != FENCE}

    def answered(self, asker: zenoh.Session, keys: list[str], payload: bytes = b"{}") -> set[str]:
        """Query every key at once; the keys some server answered ``served``."""
        pending = {k: asker.get(k, payload=payload, timeout=QUERY_S,
                                target=zenoh.QueryTarget.ALL,
                                consolidation=zenoh.ConsolidationMode.NONE) for k in keys}  # fmt: skip
        out = set()
        for k, replies in pending.items():
            for r in replies:
                if r.ok is not None and r.ok.payload.to_bytes() == b"served":
                    out.add(k)
        return out

    def close(self) -> None:
        for s in reversed(self.sessions):
            s.close()
        self.router.close()


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = Stack(tmp_path_factory.mktemp("acl"))
    time.sleep(1.0)  # declarations reach the router (a missed one shows as a failure below)
    # and the reader's subscription reached every writer: until then a client filters its
    # puts out locally, the fence too (a slow machine takes longer than the second above)
    for writer in s.writers.values():
        pub = writer.declare_publisher(FENCE)
        deadline = time.monotonic() + WAIT_S
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        pub.undeclare()
    yield s
    s.close()


def expected(identity: str, topics: list[Topic], op: str) -> set[str]:
    return {key(t) for t in topics if (t.access, op) in MAY[identity]}


@pytest.mark.parametrize("identity", sorted(MAY))
def test_each_identity_puts_exactly_what_its_marks_allow(stack, identity):
    everything = [key(t) for t in TOPICS]
    got = stack.arrived(stack.writers[identity], everything, f"from {identity}".encode())
    assert got == expected(identity, STREAMS, "publish")
    if identity == "logger":  # the reader saw every stream key: the logger identity reads all
        assert expected("surface", STREAMS, "publish") == {key(t) for t in STREAMS}


@pytest.mark.parametrize("identity", sorted(MAY))
def test_each_identity_asks_exactly_what_its_marks_allow(stack, identity):
    with stack.lock:
        stack.served.clear()
    want = expected(identity, COMMANDS, "ask")
    assert stack.answered(stack.writers[identity], [key(t) for t in COMMANDS]) == want
    with stack.lock:  # a refused query never reached a server
        assert set(stack.served) == want


def test_the_logger_is_refused_on_every_marked_key(stack):
    marked = [t for t in TOPICS if t.access in ("pilot", "control")]
    assert {t.key for t in marked} >= {"vehicle/manual", "teleop/{station}/lease", "logger/dive",
                                       "vehicle/cmd/arm", "sequencer/cmd/abort"}  # fmt: skip
    logger = stack.writers["logger"]
    keys = [key(t) for t in marked]
    assert stack.arrived(logger, keys, b"forged put") == set()
    assert stack.answered(logger, [key(t) for t in marked if t.kind == "command"]) == set()


def test_wildcards_do_not_reach_past_the_marks(stack):
    logger = stack.writers["logger"]
    wild = [f"seapick/{VEHICLE}/**", f"seapick/{VEHICLE}/vehicle/*", "seapick/*/vehicle/manual",
            f"seapick/{VEHICLE}/teleop/*/lease", f"seapick/{VEHICLE}/*/cmd/*"]  # fmt: skip
    with stack.lock:
        stack.served.clear()
    assert stack.arrived(logger, wild, b"wild put") == set()
    assert stack.answered(logger, wild) == set()
    with stack.lock:
        assert stack.served == []
    # a wildcard inside what an identity may ask still works (seapick camera list)
    assert stack.answered(logger, [f"seapick/{VEHICLE}/camera/*/info"])


def test_only_the_allowed_serve_commands(stack):
    """A forged queryable (the logger on every command, the vehicle on the lease) never
    answers: the surface hears the real servers only."""
    forgeries = []
    for identity, forged in (("logger", COMMANDS), ("vehicle", [t for t in COMMANDS
                                                                if t.access == "pilot"])):  # fmt: skip
        session = stack.client(identity)
        for t in forged:
            forgeries.append(session.declare_queryable(key(t), lambda q: q.reply(
                str(q.key_expr), b"forged"), complete=True))  # fmt: skip
    time.sleep(1.0)
    surface = stack.writers["surface"]
    replies = [surface.get(key(t), payload=b"{}", timeout=QUERY_S, target=zenoh.QueryTarget.ALL,
                           consolidation=zenoh.ConsolidationMode.NONE) for t in COMMANDS]  # fmt: skip
    payloads = [r.ok.payload.to_bytes() for rs in replies for r in rs if r.ok is not None]
    assert payloads.count(b"served") == len(COMMANDS)
    assert b"forged" not in payloads
    for q in forgeries:
        q.undeclare()


def test_error_replies_and_liveliness_pass(stack):
    surface = stack.writers["surface"]
    arm = key(next(t for t in COMMANDS if t.key == "vehicle/cmd/arm"))
    replies = list(surface.get(arm, payload=b"reject", timeout=QUERY_S))
    assert [r.err.payload.to_bytes() for r in replies if r.err is not None] == [b"rejected"]
    for identity in ("logger", "surface"):  # every identity sees who is alive
        alive = stack.writers[identity].liveliness().get(alive_key(VEHICLE, "*"), timeout=QUERY_S)
        assert alive_key(VEHICLE, "vehicle") in [str(r.ok.key_expr) for r in alive if r.ok]


def test_a_sample_carries_no_authenticated_origin(stack):
    """Why the vehicle cannot bind the lease to a session: source_info is what the publisher
    says (empty unless it fills it in), so the ACL is the guard (docs/deploy.md)."""
    got: list[zenoh.Sample] = []
    stack.reader.declare_subscriber(f"seapick/{VEHICLE}/probe/health", got.append)
    time.sleep(0.5)
    stack.writers["logger"].put(f"seapick/{VEHICLE}/probe/health", b"x")
    deadline = time.monotonic() + WAIT_S
    while not got and time.monotonic() < deadline:
        time.sleep(0.02)
    assert got and got[0].source_info is None


def test_a_latched_stream_is_served_by_its_publishers_and_asked_by_every_reader(stack):
    """A late joiner asks the publishers of a latched stream (shared/bus/join.py) for the
    newest sample: the vehicle may serve ``vehicle/params``, every identity may ask, and a
    reader's forged latch is never heard."""
    latched = [t for t in STREAMS if t.latched]
    assert "vehicle/params" in {t.key for t in latched}
    keys = [key(t) for t in latched]
    real, forged = stack.client("vehicle"), stack.client("logger")
    servers = [real.declare_queryable(k, lambda q: q.reply(str(q.key_expr), b"served"))
               for k in keys]  # fmt: skip
    servers += [forged.declare_queryable(k, lambda q: q.reply(str(q.key_expr), b"forged"))
                for k in keys]  # fmt: skip
    time.sleep(1.0)  # declarations reach the router (a missed one shows as a failure below)
    for identity in sorted(MAY):
        replies = [stack.writers[identity].get(k, timeout=QUERY_S, target=zenoh.QueryTarget.ALL,
                                               consolidation=zenoh.ConsolidationMode.NONE)
                   for k in keys]  # fmt: skip
        payloads = [r.ok.payload.to_bytes() for rs in replies for r in rs if r.ok is not None]
        assert payloads.count(b"served") == len(keys), identity
        assert b"forged" not in payloads, identity
    for q in servers:
        q.undeclare()
