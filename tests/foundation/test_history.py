"""The launcher's history (shared/runtime/history.py): the pure ring, and the server and
``fetch`` over real Zenoh sessions."""

from __future__ import annotations

import time
from collections import Counter

import pytest
import zenoh

from shared.bus import ZenohSettings
from shared.messages import (
    CommandError,
    CompressedImage,
    HistoryRequest,
    HistorySample,
    Time,
    VehicleTelemetry,
    decode,
    encode,
    encoding_of,
)
from shared.messages.core import HISTORY_MAX_SAMPLES
from shared.runtime.history import NS, HistoryServer, Kept, RecentSamples, fetch
from shared.runtime.launcher import Launcher
from shared.runtime.launchfile import free_port, load
from shared.topics import topic
from tests.foundation.stack import wait_for


def kept(t_s: float, key: str = "seapick/rov1/vehicle/telemetry", size: int = 10) -> Kept:
    return Kept(int(t_s * NS), key, "application/json", b"x" * size)


def test_the_ring_keeps_seconds_and_bytes_and_answers_a_time_range():
    ring = RecentSamples(keep_s=2.0, max_bytes=1000)
    for i in range(50):
        ring.add(kept(100.0 + i * 0.1))  # 5 s at 10 Hz
    times = [k.log_time_ns / NS for k in ring.between(0)]
    assert times[0] == pytest.approx(102.9) and times[-1] == pytest.approx(104.9)
    assert [k.log_time_ns for k in ring.between(int(104.0 * NS), int(104.5 * NS))] == [
        int((100.0 + i * 0.1) * NS) for i in range(41, 46)
    ]  # after since, up to until
    ring.add(kept(105.0, size=995))  # bytes bound: the oldest go first
    assert ring.bytes <= 1000 and ring.between(0)[-1].log_time_ns == int(105.0 * NS)
    with pytest.raises(ValueError):
        RecentSamples(0.0, 1)


@pytest.fixture
def sessions():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    client = zenoh.open(ZenohSettings(connect=(endpoint,)).to_config())
    yield router, client
    client.close()
    router.close()


def matched_publishers(client: zenoh.Session, *keys: str) -> list[zenoh.Publisher]:
    """Publishers of a just-opened raw session, once each sees the router's subscriber: until
    then Zenoh filters its writes out locally (shared/bus/join.py does this for a service)."""
    block = zenoh.CongestionControl.BLOCK  # as the topic table's telemetry: never dropped
    pubs = [client.declare_publisher(k, congestion_control=block) for k in keys]
    wait_for(lambda: all(p.matching_status.matching for p in pubs), 10, what="matching")
    return pubs


def test_a_restarted_logger_fetches_every_sample_since_a_time_but_no_video(sessions):
    router, client = sessions
    server = HistoryServer(router, "rov1", keep_s=30.0, max_bytes=1 << 20)
    telemetry = f"seapick/rov1/{topic('vehicle/telemetry').key}"
    image = f"seapick/rov1/{topic('camera/{camera}/image').relative(camera='top')}"
    to_telemetry, to_image = matched_publishers(client, telemetry, image)
    t0 = time.time_ns()
    for i in range(200):
        msg = VehicleTelemetry(stamp_ns=i, depth_m=float(i))
        to_telemetry.put(encode(msg), encoding=encoding_of(VehicleTelemetry))
        to_image.put(
            encode(
                CompressedImage(
                    timestamp=Time(sec=0, nsec=0), frame_id="top", data=b"\xff\xd8", format="jpeg"
                )
            ),
        )
    wait_for(lambda: len(server.recent) >= 200, 10, what="200 samples kept")
    got = fetch(client, "rov1", t0)
    assert [s.key for s in got] == [telemetry] * 200  # every one (no consolidation), no video
    assert got[0].payload == encode(VehicleTelemetry(stamp_ns=0, depth_m=0.0)).decode()
    assert all(s.encoding == encoding_of(VehicleTelemetry) for s in got)
    assert all(t0 < s.log_time_ns <= time.time_ns() for s in got)
    later = fetch(client, "rov1", got[99].log_time_ns)
    assert [s.payload for s in later] == [s.payload for s in got[100:]]
    server.close()


def test_a_bad_history_request_is_refused_with_the_reason(sessions):
    router, client = sessions
    server = HistoryServer(router, "rov1", keep_s=5.0, max_bytes=1 << 20)
    replies = list(client.get("seapick/rov1/launcher/history", payload=b'{"since_ns": -1}'))
    assert len(replies) == 1 and replies[0].ok is None
    assert b"since_ns" in replies[0].err.payload.to_bytes()
    # valid JSON of another type is refused, as the bus refuses it for every command
    (reply,) = client.get(
        "seapick/rov1/launcher/history",
        payload=b'{"since_ns": 1}',
        encoding=zenoh.Encoding("application/json;seapick.ArmGoto"),
    )
    assert reply.ok is None and b"seapick.ArmGoto" in reply.err.payload.to_bytes()
    assert server.refused == 2
    assert fetch(client, "rov2", 0, timeout_s=0.5) == []  # no launcher for that vehicle
    # nothing kept after that time: an error reply saying so (a silent query looks like no
    # launcher), which fetch reads as nothing to write
    (reply,) = client.get("seapick/rov1/launcher/history", payload=b'{"since_ns": 1}')
    assert reply.ok is None and b"nothing kept after 1" in reply.err.payload.to_bytes()
    assert b'"code":"rejected"' in reply.err.payload.to_bytes()
    assert fetch(client, "rov1", time.time_ns()) == []
    server.close()


def _launcher(tmp_path, logger: str):
    path = tmp_path / "launch.toml"
    path.write_text(
        f'[launch]\nvehicle = "rovh"\nsimulation = false\n'
        f'[zenoh]\nlisten = ["tcp/127.0.0.1:{free_port()}"]\n{logger}'
    )
    launcher = Launcher(load(path))
    launcher.open_network()
    return launcher


def test_the_launcher_keeps_a_history_only_for_a_recorder_and_not_what_it_leaves_out(tmp_path):
    bare = _launcher(tmp_path, "")
    try:
        assert bare.history is None  # nobody to fetch it: nothing kept, no cost
    finally:
        bare.stop()
    logged = _launcher(
        tmp_path,
        '[services.logger]\ndirectory = "logs"\nexclude_keys = ["seapick/*/sim/clock/ack"]\n',
    )
    try:
        assert logged.history is not None
        client = zenoh.open(ZenohSettings(connect=tuple(logged.spec.zenoh.listen)).to_config())
        ack, telemetry = matched_publishers(
            client, "seapick/rovh/sim/clock/ack", "seapick/rovh/vehicle/telemetry"
        )
        t0 = time.time_ns()
        ack.put(b'{"instance": "x"}')
        telemetry.put(b"{}")
        wait_for(lambda: len(logged.history.recent) >= 1, 10, what="a sample kept")
        time.sleep(0.2)
        assert [s.key for s in fetch(client, "rovh", t0)] == ["seapick/rovh/vehicle/telemetry"]
        client.close()
    finally:
        logged.stop()


def test_a_page_is_bounded_in_samples_and_bytes_and_goes_on_exactly_after_its_cut():
    ring = RecentSamples(keep_s=60.0, max_bytes=1 << 20)
    for i in range(100):
        ring.add(kept(10.0 + i * 0.01, size=10))
    ring.add(kept(5.0))  # a wall clock step back: kept after the last, never out of order
    ring.add(kept(5.0))
    times = [k.log_time_ns for k in ring.between(0)]
    assert len(times) == 102 and all(b > a for a, b in zip(times, times[1:], strict=False))
    page = ring.page(0, max_samples=30)
    assert len(page.items) == 30 and page.more
    rest = ring.page(page.items[-1].log_time_ns, max_samples=1000)
    assert not rest.more and [*page.items, *rest.items] == ring.between(0)
    by_bytes = ring.page(0, max_bytes=95)  # 10 B each: 9 fit
    assert len(by_bytes.items) == 9 and by_bytes.more
    assert ring.page(0, max_bytes=1).items == ring.between(0)[:1]  # always at least one
    upto = ring.page(0, until_ns=times[4], max_samples=5)
    assert len(upto.items) == 5 and not upto.more  # nothing more in the range asked for


def _ask(session, payload: bytes, timeout_s: float = 20.0) -> list:
    return list(
        session.get(
            "seapick/rov1/launcher/history",
            payload=payload,
            encoding=zenoh.Encoding(encoding_of(HistoryRequest)),
            timeout=timeout_s,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
    )


def _error(reply) -> CommandError:
    assert reply.ok is None
    return decode(reply.err.payload.to_bytes(), CommandError)


def _filled(bus_factory, n: int, size: int) -> tuple[HistoryServer, zenoh.Session]:
    """A history server on one bus holding ``n`` samples of ``size`` B, and a client session."""
    server = HistoryServer(
        bus_factory("launcher").session, "rov1", keep_s=600.0, max_bytes=256 << 20
    )
    for i in range(n):
        server.recent.add(kept(1000.0 + i * 1e-3, size=size))
    session = bus_factory("client").session
    # a new session learns of the queryable through the router a moment later: wait for it
    # (an event, bounded in wall time), not a race
    deadline = time.monotonic() + 30.0
    while not _ask(session, encode(HistoryRequest(since_ns=0, max_samples=1)), 2.0):
        assert time.monotonic() < deadline, "the history queryable never answered"
        time.sleep(0.05)
    return server, session


def test_an_answer_is_capped_and_says_so_and_fetch_gets_the_rest(bus_factory):
    server, session = _filled(bus_factory, 12_000, 20)
    try:
        replies = _ask(session, encode(HistoryRequest(since_ns=0)))
        got = [decode(r.ok.payload.to_bytes(), HistorySample) for r in replies]
        assert len(got) == HISTORY_MAX_SAMPLES  # the declared cap, not everything
        assert got[-1].more and not any(s.more for s in got[:-1])  # cut, and it says so
        few = _ask(session, encode(HistoryRequest(since_ns=0, max_samples=7)))
        assert len(few) == 7
        small = _ask(session, encode(HistoryRequest(since_ns=0, max_bytes=100)))
        assert len(small) == 5  # 20 B payloads
        every = fetch(session, "rov1", 0)
        assert [s.log_time_ns for s in every] == [k.log_time_ns for k in server.recent.between(0)]
        assert server.cut >= 3
    finally:
        server.close()


def test_oversized_or_malformed_requests_get_a_clear_error_and_never_stall_it(bus_factory):
    server, session = _filled(bus_factory, 20_000, 200)
    try:
        huge = b'{"since_ns": 0, "pad": "' + b"x" * (4 << 20) + b'"}'
        (reply,) = _ask(session, huge)
        err = _error(reply)
        assert err.code == "invalid" and f"request of {len(huge)} B, at most" in err.reason
        for payload, what in (
            (b'{"since_ns": 0, "max_samples": 1000000}', "max_samples"),
            (b'{"since_ns": 0, "max_bytes": 0}', "max_bytes"),
            (b'{"since_ns": 1e400}', "since_ns"),
            (b"[" * 500, "Expected `object`, got `array`"),
            (b'{"since_ns": ', "malformed JSON"),
        ):
            (reply,) = _ask(session, payload)
            err = _error(reply)
            assert err.code == "invalid" and what in err.reason, (payload, err)
        # one that decodes but asks for nothing is refused, not invalid (the codec accepts it)
        (reply,) = _ask(session, b'{"since_ns": 5, "until_ns": 4}')
        err = _error(reply)
        assert err.code == "rejected" and "until_ns 4 is before since_ns 5" in err.reason
        # a burst of the largest answers and oversized requests at once: every query answered
        # (samples, or refused as busy), none left to time out, and it still answers after
        handlers = [
            session.get(
                "seapick/rov1/launcher/history",
                payload=huge if i % 2 else encode(HistoryRequest(since_ns=0)),
                timeout=60.0,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
            for i in range(40)
        ]
        outcomes = Counter()
        for h in handlers:
            replies = list(h)
            assert replies, "a query went unanswered"
            if replies[0].ok is not None:
                assert len(replies) == HISTORY_MAX_SAMPLES and all(r.ok for r in replies)
                outcomes["answered"] += 1
            else:
                outcomes[_error(replies[0]).code] += 1
        assert outcomes["invalid"] == 20 and outcomes["answered"] >= 1
        assert outcomes["answered"] + outcomes["unavailable"] == 20
        assert server.busy == outcomes["unavailable"]
        assert len(fetch(session, "rov1", 0)) == 20_000
    finally:
        server.close()
