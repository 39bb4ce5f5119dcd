"""The vehicle service as a real process on a real bus, against a scripted MAVLink peer:
telemetry rate, refusals without an autopilot, bad input sends nothing, garbage bytes, link
loss and recovery over UDP and TCP."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from services.vehicle.link import Codec
from shared.bus import CommandInvalid, CommandRejected
from shared.messages import CommandError, Health, decode
from shared.messages.vehicle import (
    ArmRequest,
    HoldDepthRequest,
    MoveRequest,
    SetModeRequest,
    VehicleTelemetry,
)
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH, topic
from tests.foundation.stack import wait_for
from tests.vehicle.mav import ALT_HOLD, MANUAL

TELEMETRY = topic("vehicle/telemetry")
STEERING = {"COMMAND_LONG", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET", "PARAM_SET"}


class Observer:
    def __init__(self, bus) -> None:
        self.bus = bus
        self.tm: list[VehicleTelemetry] = []
        self.health: dict[str, Health] = {}
        bus.subscribe(TELEMETRY, self.tm.append)
        bus.subscribe(HEALTH, lambda h: self.health.__setitem__(h.service, h))

    def last(self) -> VehicleTelemetry | None:
        return self.tm[-1] if self.tm else None

    def link(self, state: str, timeout: float = 10.0) -> VehicleTelemetry:
        return wait_for(
            lambda: (t := self.last()) is not None and t.link == state and t,
            timeout,
            what=f"telemetry link {state}",
        )

    def raw(self, name: str, payload: bytes) -> CommandError:
        key = self.bus.key(topic(f"vehicle/cmd/{name}"))
        for reply in self.bus.session.get(key, payload=payload, timeout=3.0):
            assert reply.err is not None, "a bad request was accepted"
            return decode(reply.err.payload.to_bytes(), CommandError)
        raise AssertionError("no answer")


def test_without_an_autopilot_telemetry_flows_and_commands_are_refused(service, bus_factory, peer):
    obs = Observer(bus_factory("observer"))
    proc = service()
    obs.link("waiting", 20)
    start, n0 = time.monotonic(), len(obs.tm)
    time.sleep(1.5)
    rate = (len(obs.tm) - n0) / (time.monotonic() - start)
    assert rate >= 10.0, f"telemetry at {rate:.1f} Hz"
    with pytest.raises(CommandRejected, match=r"autopilot link lost \(no HEARTBEAT heard"):
        obs.bus.request(topic("vehicle/cmd/arm"), ArmRequest(), timeout=5.0)
    wait_for(
        lambda: "vehicle" in obs.health and obs.health["vehicle"].state == "degraded",
        5,
        what="degraded health",
    )
    assert "waiting for the autopilot" in obs.health["vehicle"].last_error
    assert {"HEARTBEAT", "MANUAL_CONTROL"} <= peer.names() and not peer.names() & STEERING
    assert proc.poll() is None


def test_bad_input_is_refused_clearly_and_nothing_reaches_the_autopilot(service, bus_factory, peer):
    obs = Observer(bus_factory("observer"))
    peer.heartbeat = (True, ALT_HOLD, 4)
    # no link upkeep (stream requests, origin): this peer answers none, so they would be resent
    service(request_streams=False, set_ekf_origin=False)
    obs.link("connected", 20)
    time.sleep(0.3)
    since = time.monotonic()
    assert "malformed JSON" in obs.raw("hold_depth", b'{"depth_m": NaN}').reason
    err = obs.raw("hold_depth", b'{"depth_m": null}')
    assert err.code == "invalid" and "Expected `float`, got `null` - at `$.depth_m`" in err.reason
    assert (
        "Expected `int` <= 1000 - at `$.x`"
        in obs.raw("move", b'{"x": 5000, "duration_s": 1}').reason
    )
    with pytest.raises(CommandRejected, match="depth_m must be a number in 0..50 m, got 80.0"):
        obs.bus.request(topic("vehicle/cmd/hold_depth"), HoldDepthRequest(depth_m=80.0), timeout=5)
    with pytest.raises(CommandRejected, match="unknown mode 'WARP'"):
        obs.bus.request(topic("vehicle/cmd/set_mode"), SetModeRequest(mode="WARP"), timeout=5)
    with pytest.raises(CommandInvalid):
        obs.bus.request(topic("vehicle/cmd/move"), MoveRequest(x=1, duration_s=-1.0), timeout=5)
    obs.bus.session.put(
        obs.bus.key(topic("vehicle/manual")), b'{"x": 5000, "z": 500}'
    )  # pilot stream
    wait_for(
        lambda: obs.health["vehicle"].counters.get("bus.dropped", 0) >= 1,
        5,
        what="the bad input dropped",
    )
    time.sleep(0.5)
    assert not peer.names(since) & STEERING
    assert all((m.x, m.y, m.z, m.r) == (0, 0, 500, 0) for m in peer.frames("MANUAL_CONTROL", since))


def test_garbage_bytes_are_counted_and_the_link_stays_up(service, bus_factory, peer):
    obs = Observer(bus_factory("observer"))
    peer.heartbeat = (False, MANUAL, 3)
    proc = service()
    obs.link("connected", 20)
    rnd = bytes((i * 7919 + 13) % 256 for i in range(4096))
    for _ in range(20):
        peer.send_bytes(rnd)
        peer.send_bytes(b"\xfd\xff\x00\x00\x00\x01\x01" + b"\x00" * 40)  # a header with no body
        time.sleep(0.05)
    wait_for(
        lambda: (
            obs.health.get("vehicle") and obs.health["vehicle"].counters.get("mavlink.bad", 0) > 0
        ),
        5,
        what="bad bytes counted",
    )
    time.sleep(1.5)
    assert obs.last().link == "connected" and proc.poll() is None


def test_link_loss_is_reported_commands_refused_and_recovery_is_automatic(
    service, bus_factory, peer
):
    obs = Observer(bus_factory("observer"))
    peer.heartbeat = (False, MANUAL, 3)
    service(link_timeout_s=2.0)
    obs.link("connected", 20)
    peer.heartbeat = None
    lost = obs.link("lost", 6)
    assert lost.heartbeat_age_s >= 2.0
    with pytest.raises(
        CommandRejected, match=r"autopilot link lost \(no HEARTBEAT for \d+\.\d s\)"
    ):
        obs.bus.request(topic("vehicle/cmd/arm"), ArmRequest(), timeout=5)
    peer.heartbeat = (False, MANUAL, 3)
    obs.link("connected", 5)
    wait_for(
        lambda: obs.health["vehicle"].counters.get("link.losses", 0) == 1,
        5,
        what="one loss counted",
    )


def test_tcp_link_reconnects_after_the_autopilot_drops_it(service, bus_factory):
    obs = Observer(bus_factory("observer"))
    port = free_port()
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", port))
    server.listen(2)
    server.settimeout(10)
    accepted, stop_hb = [], threading.Event()

    def autopilot():  # two sessions: the first is dropped after 1.5 s
        codec = Codec(1, 1)
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        for session in range(2):
            conn, _ = server.accept()
            accepted.append(time.monotonic())
            end = time.monotonic() + (1.5 if session == 0 else 30)
            while time.monotonic() < end and not stop_hb.is_set():
                try:
                    conn.sendall(
                        codec.encode(mavlink.MAVLink_heartbeat_message(12, 3, 81, 19, 3, 3))
                    )
                except OSError:
                    break
                time.sleep(0.2)
            conn.close()

    t = threading.Thread(target=autopilot, daemon=True)
    t.start()
    try:
        service(mavlink=f"tcp:127.0.0.1:{port}", reconnect_s=0.2)
        obs.link("connected", 20)
        wait_for(lambda: len(accepted) == 2, 10, what="the service reconnecting")
        time.sleep(0.5)
        assert obs.last().link == "connected"
        wait_for(
            lambda: (
                obs.health.get("vehicle")
                and obs.health["vehicle"].counters.get("link.opens", 0) >= 2
            ),
            5,
            what="two opens in health",
        )
    finally:
        stop_hb.set()
        server.close()
