"""Real processes: two services talk over the bus; bad payloads; clean stop; the sim clock."""

import signal
import time

from shared.messages import Clock, Health
from shared.topics import CLOCK, HEALTH
from tests.components.messages import REPORT, TICKS
from tests.foundation.stack import spawn_component, stop, wait_for


def test_two_services_exchange_messages_and_requests(router, child_env, bus_factory):
    obs = bus_factory("observer")
    reports, health = [], {}
    obs.subscribe(REPORT, reports.append)
    obs.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    pinger = spawn_component(
        "tests.components.pinger", "pinger", router, child_env, {"timer_hz": 20}
    )
    listener = spawn_component(
        "tests.components.listener", "listener", router, child_env, {"ping_every": 5}
    )
    try:
        wait_for(lambda: any(r.reply.startswith("pong") for r in reports), 20, what="a pong report")
        r = next(r for r in reports if r.reply.startswith("pong"))
        assert r.reply == f"pong {r.last_tick}"
        wait_for(
            lambda: health.get("pinger") and health["pinger"].counters.get("pings", 0) >= 1,
            10,
            what="pinger health counting pings",
        )
        assert health["pinger"].state == "ok"
    finally:
        stop(pinger), stop(listener)


def test_malformed_payloads_leave_the_service_healthy(router, child_env, bus_factory):
    obs = bus_factory("observer")
    health: dict[str, Health] = {}
    obs.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    listener = spawn_component("tests.components.listener", "listener", router, child_env)
    try:
        wait_for(lambda: "listener" in health, 15, what="listener health")
        # its health comes before its subscriptions: put once the listener's is known here
        pub = obs.session.declare_publisher(obs.key(TICKS))
        wait_for(lambda: pub.matching_status.matching, 15, what="the listener subscribed")
        for bad in (b"\x00\xff", b"[]", b'{"n": "x"}', b'{"n": 1.5}', b"{}" * 1000):
            pub.put(bad)
        wait_for(
            lambda: health["listener"].counters.get("bus.dropped", 0) >= 5,
            10,
            what="5 drops counted in health",
        )
        assert health["listener"].state == "ok"
        assert listener.poll() is None
    finally:
        out = stop(listener)
    assert "dropped a sample on seapick/rov1/pinger/ticks (expected seapick_test.Tick)" in out


def test_sigterm_stops_a_service_within_two_seconds(router, child_env, bus_factory):
    obs = bus_factory("observer")
    health = {}
    obs.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    pinger = spawn_component("tests.components.pinger", "pinger", router, child_env)
    wait_for(lambda: "pinger" in health, 15, what="pinger health")
    t0 = time.monotonic()
    pinger.send_signal(signal.SIGTERM)
    pinger.wait(5)
    assert time.monotonic() - t0 < 2.0
    assert pinger.returncode == 0


def test_sim_clock_timer_runs_speed_times_faster(router, child_env, bus_factory):
    """10 Hz in sim time at speed 10 is 100 Hz of wall time."""
    obs = bus_factory("observer")
    ticks, clocks = [], []
    obs.subscribe(TICKS, lambda m: ticks.append(time.monotonic()))
    obs.subscribe(CLOCK, lambda m: clocks.append((time.monotonic(), m.stamp_ns)))
    clock = spawn_component("sim.clock", "sim.clock", router, child_env, {"rate_hz": 100}, speed=10)
    pinger = spawn_component(
        "tests.components.pinger",
        "pinger",
        router,
        child_env,
        {"timer_hz": 10},
        sim_time=True,
        speed=10,
    )
    try:
        wait_for(lambda: len(ticks) > 20, 20, what="ticks")
        start = len(ticks)
        time.sleep(3.0)
        window = ticks[start:]
        rate = (len(window) - 1) / (window[-1] - window[0])
        assert 80 <= rate <= 115, f"timer ran at {rate:.1f} Hz wall, expected ~100"
        (w0, s0), (w1, s1) = clocks[len(clocks) // 4], clocks[-1]
        speed = (s1 - s0) / 1e9 / (w1 - w0)
        assert 9.0 <= speed <= 11.0, f"sim clock ran at {speed:.2f}x"
        assert isinstance(Clock, type)
    finally:
        stop(pinger), stop(clock)


def test_a_paced_clock_waits_for_a_stalled_service_and_not_for_a_dead_one(
    router, child_env, bus_factory
):
    """SIGSTOP stands for a process the OS does not schedule: paced time holds for it (at most
    max_lag ahead), runs on when it resumes, and stops waiting once it is silent too long."""
    obs = bus_factory("observer")
    clocks = []
    obs.subscribe(CLOCK, lambda m: clocks.append((time.monotonic(), m.stamp_ns, m.paced)))
    config = {"rate_hz": 50, "pace": True, "max_lag_wall_s": 0.1, "ack_timeout_s": 2.5}
    clock = spawn_component("sim.clock", "sim.clock", router, child_env, config, speed=10)
    pinger = spawn_component(
        "tests.components.pinger", "pinger", router, child_env, sim_time=True, speed=10
    )

    def sim_s_over(wall_s: float) -> float:
        start = clocks[-1]
        time.sleep(wall_s)
        return (clocks[-1][1] - start[1]) / 1e9

    try:
        wait_for(lambda: len(clocks) > 50, 20, what="clock ticks")
        time.sleep(1.0)  # the pinger is up and acknowledging
        assert all(paced for _, _, paced in clocks)
        assert 7.0 <= sim_s_over(1.0) <= 13.0  # ~10x while everyone keeps up
        pinger.send_signal(signal.SIGSTOP)
        held = sim_s_over(1.5)
        assert held <= 10 * 0.1 + 0.6, f"time ran {held:.2f} s while the pinger was stopped"
        pinger.send_signal(signal.SIGCONT)
        time.sleep(0.3)
        assert sim_s_over(1.0) >= 7.0  # running again
        pinger.kill()
        pinger.wait(5)
        time.sleep(2.7)  # past ack_timeout_s: the dead pinger no longer holds time
        assert sim_s_over(1.0) >= 7.0
    finally:
        pinger.send_signal(signal.SIGCONT) if pinger.poll() is None else None
        stop(pinger), stop(clock)
