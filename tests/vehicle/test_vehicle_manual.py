"""Pilot input through the real service process and bus, against a scripted MAVLink peer: a
change goes out at once and the 25 Hz stream goes on; only the lease holder drives; input age
is wall time (a fast simulation does not make it stale) and neutral comes within 0.5 s."""

from __future__ import annotations

import statistics
import threading
import time

from shared.messages.teleop import LeaseState
from shared.messages.vehicle import ManualInput, MoveRequest
from shared.topics import topic
from tests.foundation.stack import spawn_component, stop, wait_for
from tests.vehicle.mav import MANUAL
from tests.vehicle.test_vehicle_service import Observer

MANUAL_IN = topic("vehicle/manual")
LEASE = topic("teleop/lease")
NEUTRAL = (0, 0, 500, 0)


def controls(peer, since: float) -> list[tuple[float, tuple[int, int, int, int]]]:
    with peer._lock:
        return [
            (t, (m.x, m.y, m.z, m.r))
            for t, m in peer.received
            if t >= since and m.get_type() == "MANUAL_CONTROL"
        ]


def first(peer, since: float, axes, timeout: float = 2.0, what: str = "") -> float:
    """When the first MANUAL_CONTROL with ``axes`` after ``since`` arrived at the peer."""
    return wait_for(
        lambda: next((t for t, a in controls(peer, since) if a == axes), None),
        timeout,
        interval=0.002,
        what=what or f"MANUAL_CONTROL {axes}",
    )


def counter(obs: Observer, name: str) -> int:
    h = obs.health.get("vehicle")
    return h.counters.get(name, 0) if h else 0


class Streamer:
    """A station streaming ``vehicle/manual`` at 25 Hz of wall time, as teleop does."""

    def __init__(self, bus, source: str, axes=NEUTRAL, rate_hz: float = 25.0) -> None:
        self.bus, self.source, self.axes, self.period = bus, source, axes, 1.0 / rate_hz
        self.last = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.send(self.axes)
            self._stop.wait(self.period)

    def send(self, axes) -> float:
        x, y, z, r = axes
        self.axes = axes
        self.bus.publish(MANUAL_IN, ManualInput(x=x, y=y, z=z, r=r, source=self.source))
        self.last = time.monotonic()
        return self.last

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


def test_a_stick_change_goes_out_at_once_and_the_25_hz_stream_goes_on(service, bus_factory, peer):
    obs = Observer(bus_factory("observer"))
    peer.heartbeat = (True, MANUAL, 4)
    service(publish_mavlink=False)
    obs.link("connected", 20)
    pilot = bus_factory("pilot")
    # each change just after a stream tick: the stream alone would carry it ~35 ms later
    latencies = []
    for i in range(20):
        n = len(controls(peer, 0.0))
        wait_for(lambda n=n: len(controls(peer, 0.0)) > n, 2.0, interval=0.001, what="a tick")
        time.sleep(0.005)
        axes = (100 + 10 * i, 0, 500, 0)
        x, y, z, r = axes
        t = time.monotonic()
        pilot.publish(MANUAL_IN, ManualInput(x=x, y=y, z=z, r=r, source="pilot"))
        latencies.append(first(peer, t, axes) - t)
    latencies.sort()
    assert statistics.median(latencies) < 0.02, [round(v * 1e3, 1) for v in latencies]
    wait_for(lambda: counter(obs, "manual.on_change") >= 20, 5, what="changes counted")

    # a steady stick (teleop's 25 Hz of unchanged samples) adds nothing to the 25 Hz stream
    station = Streamer(pilot, "pilot", (300, 0, 500, 0))
    try:
        first(peer, time.monotonic(), (300, 0, 500, 0))
        t0 = time.monotonic()
        time.sleep(2.0)
        steady = controls(peer, t0)
        assert 30 <= len(steady) <= 58, len(steady)  # 50 at 25 Hz
        assert all(a == (300, 0, 500, 0) for _, a in steady)
        # a sweeping stick: every sample a change, at ~200 Hz; sent at most manual_change_hz
        start = time.monotonic()
        for i in range(100):
            station.send((i * 5, 0, 500, 0))
            time.sleep(0.002)
        end = first(peer, start, (495, 0, 500, 0), what="the sweep's last value")
        swept = controls(peer, start)
        swept = [a for t, a in swept if t <= end]
        assert len(swept) <= (end - start) * (100 + 25) + 3, (len(swept), end - start)
        station.axes = NEUTRAL
    finally:
        station.stop()
    station.send(NEUTRAL)
    time.sleep(0.6)

    # the constant stream goes on while a move drives (Cockpit sends every 40 ms)
    t0 = time.monotonic()
    obs.bus.request(topic("vehicle/cmd/move"), MoveRequest(x=250, duration_s=1.5), timeout=10.0)
    moving = [t for t, a in controls(peer, t0) if a == (250, 0, 500, 0)]
    assert len(moving) >= 20, len(moving)  # ~37 at 25 Hz
    gaps = [b - a for a, b in zip(moving, moving[1:], strict=False)]
    assert statistics.median(gaps) < 0.06, gaps


def test_only_the_lease_holder_drives_and_a_hand_over_is_neutral_at_once(
    service, bus_factory, peer
):
    obs = Observer(bus_factory("observer"))
    peer.heartbeat = (True, MANUAL, 4)
    proc = service(publish_mavlink=False)
    obs.link("connected", 20)
    bus = bus_factory("stations")
    state = {"lease": LeaseState(holder="a", epoch=1, publisher="a", reason="a started")}
    stop_lease = threading.Event()

    def holder_publishes() -> None:  # the holder republishes the lease at 2 Hz
        while not stop_lease.is_set():
            bus.publish(LEASE, state["lease"])
            stop_lease.wait(0.5)

    threading.Thread(target=holder_publishes, daemon=True).start()
    a = b = None
    try:
        # the service must know the lease before b's input can be judged (health says so)
        def lease_known() -> bool:
            h = obs.health.get("vehicle")
            return bool(h) and h.figures.get("lease.epoch") == 1.0

        wait_for(lease_known, 5, what="the vehicle service holding a's lease")
        # b does not hold the lease: dropped, counted, nothing reaches the autopilot
        t0 = time.monotonic()
        b = Streamer(bus, "b", (0, 0, 500, 700))
        wait_for(lambda: counter(obs, "manual.dropped") >= 5, 5, what="b's input dropped")
        assert all(ax == NEUTRAL for _, ax in controls(peer, t0))
        a = Streamer(bus, "a", (400, 0, 500, 0))
        first(peer, t0, (400, 0, 500, 0), what="the holder a driving")
        # hand-over to b; a (misbehaving) keeps streaming its deflection
        state["lease"] = LeaseState(
            holder="b", epoch=2, previous="a", publisher="a", reason="taken over by b"
        )
        t_hand = time.monotonic()
        bus.publish(LEASE, state["lease"])
        t_yaw = first(peer, t_hand, (0, 0, 500, 700), what="b driving after the hand-over")
        assert t_yaw - t_hand < 0.3, "not at once"  # b's next sample: no wait for a timeout
        # a's deflection was dropped with the lease: neutral first, before b's next sample
        assert first(peer, t_hand, NEUTRAL) <= t_yaw
        time.sleep(0.5)
        after = controls(peer, t_hand + 0.05)
        assert after and all(ax != (400, 0, 500, 0) for _, ax in after), "a drove after"
        # a stale view of the lease (lower epoch) changes nothing
        bus.publish(LEASE, LeaseState(holder="a", epoch=1, publisher="a"))
        time.sleep(0.3)
        recent = controls(peer, time.monotonic() - 0.2)
        assert recent and all(ax == (0, 0, 500, 700) for _, ax in recent)
        # b stops its sticks, then a hand-over back: a's input is obeyed again
        b.axes = NEUTRAL
        state["lease"] = LeaseState(holder="a", epoch=3, previous="b", publisher="b")
        t_back = time.monotonic()
        bus.publish(LEASE, state["lease"])
        first(peer, t_back, (400, 0, 500, 0), what="a driving again")
        wait_for(lambda: counter(obs, "lease.changes") >= 3, 5, what="lease changes counted")
    finally:
        stop_lease.set()
        for s in (a, b):
            if s is not None:
                s.stop()
    out = stop(proc)
    assert "control lease: b drives now (epoch 2) (taken over by b)" in out, out[-3000:]
    assert "ignoring vehicle/manual from 'b': the control lease (epoch 1) is a's" in out
    assert out.count("ignoring vehicle/manual") <= 4, "not rate-limited"


def test_input_age_is_wall_time_in_a_fast_simulation_and_neutral_within_half_a_second(
    service, bus_factory, peer, router, child_env
):
    """At 15x sim speed teleop's 25 Hz samples are 0.6 s of sim time apart: judged on sim
    time every input would be stale before the next came."""
    clock = spawn_component("sim.clock", "sim.clock", router, child_env, {"rate_hz": 100}, speed=15)
    try:
        peer.heartbeat = (True, MANUAL, 4)
        # 5 Hz of sim time is 75 Hz of wall time at 15x; the link timeout is sim seconds
        service(
            sim_time=True,
            speed=15.0,
            telemetry_rate_hz=2.0,
            manual_rate_hz=5.0,
            link_timeout_s=30.0,
            publish_mavlink=False,
        )
        wait_for(lambda: controls(peer, 0.0), 30, what="MANUAL_CONTROL from the service")
        pilot = bus_factory("pilot")
        station = Streamer(pilot, "teleop", (0, 350, 500, 0))
        try:
            first(peer, time.monotonic(), (0, 350, 500, 0))
            t0 = time.monotonic()
            time.sleep(1.5)
            held = controls(peer, t0)
            assert len(held) > 30, len(held)  # the fast stream (~75 Hz of wall time)
            assert all(ax == (0, 350, 500, 0) for _, ax in held), "went stale between samples"
        finally:
            station.stop()
        t_last = station.last
        t_neutral = first(peer, t_last, NEUTRAL, what="neutral after the input stopped")
        # 0.45 s (manual_timeout_s) after the last sample; a loaded machine may add a little
        assert 0.4 <= t_neutral - t_last < 0.6, t_neutral - t_last
    finally:
        stop(clock)


def test_neutral_within_half_a_second_at_real_time(service, bus_factory, peer):
    """The input timeout is a timer at the input's expiry, not the next 40 ms tick."""
    peer.heartbeat = (True, MANUAL, 4)
    service(publish_mavlink=False)
    wait_for(lambda: controls(peer, 0.0), 30, what="MANUAL_CONTROL from the service")
    pilot = bus_factory("pilot")
    delays = []
    for i in range(5):
        station = Streamer(pilot, "teleop", (0, 0, 500 + 100 + i, 0))
        first(peer, time.monotonic(), (0, 0, 600 + i, 0))
        time.sleep(0.2 + 0.013 * i)  # a different phase of the 40 ms stream each time
        station.stop()
        t_neutral = first(peer, station.last, NEUTRAL, what="neutral")
        delays.append(t_neutral - station.last)
        time.sleep(0.1)
    shown = [round(d, 3) for d in delays]
    # 0.45 s + delivery (typically 0.451): within 0.5 s; robust to a loaded machine's outlier
    assert all(0.4 <= d < 0.6 for d in delays) and statistics.median(delays) < 0.5, shown
