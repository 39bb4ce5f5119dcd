"""The launcher's history (shared/runtime/history.py): the pure ring, and the server and
``fetch`` over real Zenoh sessions."""

from __future__ import annotations

import time

import pytest
import zenoh

from shared.bus import ZenohSettings
from shared.messages import CompressedImage, Time, VehicleTelemetry, encode, encoding_of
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


def test_a_restarted_logger_fetches_every_sample_since_a_time_but_no_video(sessions):
    router, client = sessions
    server = HistoryServer(router, "rov1", keep_s=30.0, max_bytes=1 << 20)
    telemetry = f"seapick/rov1/{topic('vehicle/telemetry').key}"
    image = f"seapick/rov1/{topic('camera/{camera}/image').relative(camera='top')}"
    t0 = time.time_ns()
    for i in range(200):
        msg = VehicleTelemetry(stamp_ns=i, depth_m=float(i))
        client.put(telemetry, encode(msg), encoding=encoding_of(VehicleTelemetry))
        client.put(
            image,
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
        t0 = time.time_ns()
        client.put("seapick/rovh/sim/clock/ack", b'{"instance": "x"}')
        client.put("seapick/rovh/vehicle/telemetry", b"{}")
        wait_for(lambda: len(logged.history.recent) >= 1, 10, what="a sample kept")
        time.sleep(0.2)
        assert [s.key for s in fetch(client, "rovh", t0)] == ["seapick/rovh/vehicle/telemetry"]
        client.close()
    finally:
        logged.stop()
