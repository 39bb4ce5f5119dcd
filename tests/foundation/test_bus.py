"""The bus over real Zenoh sessions: typed pub/sub, drops, request/reply, loop dispatch."""

import asyncio
import threading
import time

import pytest

from shared.bus import CommandRejected, CommandUnavailable, Reject
from shared.messages import Accepted, CommandError, Health, decode
from shared.topics import Topic
from tests.components.messages import PING, REPORT, TICKS, Ping, Report, Tick
from tests.foundation.stack import wait_for


def test_typed_publish_subscribe(bus_factory):
    a, b = bus_factory("a"), bus_factory("b")
    got = []
    b.subscribe(REPORT, got.append)
    time.sleep(0.3)
    a.publish(REPORT, Report(stamp_ns=5, ticks=1, last_tick=2, reply="x"))
    wait_for(lambda: got, 3, what="a report")
    assert got[0] == Report(stamp_ns=5, ticks=1, last_tick=2, reply="x")
    with pytest.raises(TypeError, match="carries seapick_test.Report|carries Report"):
        a.publish(REPORT, Health(service="a", state="ok"))


def test_a_publication_after_close_is_dropped_not_an_error(bus_factory):
    """A capture thread's last frame can come after its service closed the bus."""
    a = bus_factory("a")
    a.publish(REPORT, Report(ticks=1, last_tick=1, reply="before"))  # its publisher is declared
    a.close()
    a.publish(REPORT, Report(ticks=2, last_tick=2, reply="after"))
    assert a.published[REPORT.key] == 1
    with pytest.raises(TypeError):  # a wrong type is still the caller's error
        a.publish(REPORT, Health(service="a", state="ok"))


def test_malformed_samples_are_dropped_counted_and_logged(bus_factory, caplog):
    a, b = bus_factory("a"), bus_factory("b")
    got = []
    sub = b.subscribe(REPORT, got.append)
    time.sleep(0.3)
    key = a.key(REPORT)
    for bad in (b"garbage", b'{"ticks": "many"}', b'{"ticks": 1}'):
        a.session.put(key, bad)
    a.publish(REPORT, Report(ticks=1, last_tick=1, reply="ok"))
    wait_for(lambda: got, 3, what="the valid report")
    wait_for(lambda: b.dropped[key] == 3, 3, what="3 drops")
    assert sub.dropped == 3 and sub.received == 1
    text = caplog.text
    assert key in text and "seapick_test.Report" in text


def test_request_reply_accept_reject_invalid_unavailable(bus_factory):
    srv, cli = bus_factory("srv"), bus_factory("cli")

    def handle(req: Ping) -> Accepted:
        if req.text == "no":
            raise Reject("not today")
        return Accepted(detail="pong " + req.text)

    srv.serve(PING, handle)
    time.sleep(0.3)
    assert cli.request(PING, Ping(text="a")).detail == "pong a"
    with pytest.raises(CommandRejected, match="not today"):
        cli.request(PING, Ping(text="no"))
    nobody = Topic("nobody/ping", Ping, kind="command", qos="command", reply=Accepted)
    with pytest.raises(CommandUnavailable, match="no service answers"):
        cli.request(nobody, Ping(), timeout=0.5)


def test_invalid_request_is_answered_as_invalid(bus_factory):
    srv, cli = bus_factory("srv"), bus_factory("cli")
    srv.serve(PING, lambda req: Accepted())
    time.sleep(0.3)
    # A raw requester sending a payload of the wrong shape gets an error reply saying why.
    replies = list(cli.session.get(cli.key(PING), payload=b'{"text": 5}', timeout=2))
    assert len(replies) == 1 and replies[0].ok is None
    err = decode(replies[0].err.payload.to_bytes(), CommandError)
    assert err.code == "invalid" and "text" in err.reason
    assert srv.dropped[srv.key(PING)] == 1


def test_a_request_encoded_as_another_schema_is_invalid(bus_factory):
    """Valid JSON of another type (say a {} Empty sent to a key that takes Ping) is refused by
    its encoding's schema name; a plain JSON encoding is read as the key's type."""
    srv, cli = bus_factory("srv"), bus_factory("cli")
    srv.serve(PING, lambda req: Accepted(detail=req.text))
    time.sleep(0.3)
    key = cli.key(PING)
    wrong = list(cli.session.get(key, payload=b"{}", encoding="application/json;seapick.Empty"))
    err = decode(wrong[0].err.payload.to_bytes(), CommandError)
    assert err.code == "invalid" and "seapick.Empty" in err.reason
    plain = list(cli.session.get(key, payload=b'{"text": "hi"}', encoding="application/json"))
    assert plain[0].ok is not None
    assert decode(plain[0].ok.payload.to_bytes(), Accepted).detail == "hi"


def test_callbacks_run_on_the_service_loop_thread(bus_factory, loop_thread):
    seen_threads = set()
    done = threading.Event()

    async def setup():
        bus = bus_factory("svc", loop=asyncio.get_running_loop())

        async def on_report(msg):
            seen_threads.add(threading.get_ident())
            if msg.ticks == 20:
                done.set()

        def on_ping(req):
            seen_threads.add(threading.get_ident())
            return Accepted()

        bus.subscribe(REPORT, on_report)
        bus.serve(PING, on_ping)
        return threading.get_ident()

    loop_id = loop_thread.run(setup())
    pub = bus_factory("pub")
    time.sleep(0.3)
    for i in range(1, 21):
        pub.publish(REPORT, Report(ticks=i, last_tick=i, reply=""))
    pub.request(PING, Ping())
    assert done.wait(5)
    assert seen_threads == {loop_id}


def test_samples_of_two_keys_reach_the_loop_in_the_order_they_were_published(
    bus_factory, loop_thread
):
    """Lockstep's order rule rests on it: a sample published before a clock tick reaches the
    loop before the tick, whichever subscription each one came by."""
    got: list[tuple[str, int]] = []
    done = threading.Event()
    n = 300

    async def setup():
        bus = bus_factory("svc", loop=asyncio.get_running_loop())
        bus.deliver_in_link_order()  # as every process in sim time does
        bus.subscribe(TICKS, lambda m: got.append(("tick", m.n)))

        def on_report(m):
            got.append(("report", m.ticks))
            if m.ticks == n - 1:
                done.set()

        bus.subscribe(REPORT, on_report)

    loop_thread.run(setup())
    pub = bus_factory("pub")
    time.sleep(0.3)
    sent = []
    for i in range(n):
        pub.publish(TICKS, Tick(n=i))
        pub.publish(REPORT, Report(ticks=i, last_tick=i, reply=""))
        sent += [("tick", i), ("report", i)]
    assert done.wait(10), f"{len(got)} of {2 * n} delivered"
    assert got == sent


def test_async_request_does_not_block_the_loop(bus_factory, loop_thread):
    srv = bus_factory("srv")
    srv.serve(PING, lambda req: (time.sleep(0.2), Accepted(detail=req.text))[1])
    time.sleep(0.3)

    async def client():
        bus = bus_factory("cli", loop=asyncio.get_running_loop())
        ticks = 0

        async def ticker():
            nonlocal ticks
            while True:
                ticks += 1
                await asyncio.sleep(0.01)

        t = asyncio.create_task(ticker())
        reply = await bus.arequest(PING, Ping(text="slow"), timeout=2)
        t.cancel()
        return reply.detail, ticks

    detail, ticks = loop_thread.run(client())
    assert detail == "slow"
    assert ticks >= 5  # the loop kept running while the request was in flight


def test_a_wildcard_query_gets_one_reply_per_service(bus_factory):
    info = Topic(
        "camera/{camera}/test_info",
        Ping,
        kind="command",
        qos="command",
        reply=Accepted,
        publisher="test",
    )
    for name in ("top", "side"):
        srv = bus_factory(f"camera_{name}")
        srv.serve(info, lambda req, name=name: Accepted(detail=name), camera=name)
    cli = bus_factory("cli")
    time.sleep(0.3)
    replies = list(cli.session.get(cli.pattern(info), payload=b"{}", timeout=2))
    keys = sorted(str(r.ok.key_expr) for r in replies)
    assert keys == ["seapick/rov1/camera/side/test_info", "seapick/rov1/camera/top/test_info"]
