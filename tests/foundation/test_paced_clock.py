"""The paced sim clock's arithmetic (sim/clock/publisher.py PacedTime), without processes."""

from sim.clock.publisher import PacedTime

S = 1_000_000_000


def paced(**kw) -> PacedTime:
    args = dict(start_ns=100 * S, wall=0.0, speed=10.0, max_lag_wall_s=0.2, ack_timeout_s=1.0)
    return PacedTime(**{**args, **kw})


def test_without_acks_time_runs_at_the_speed():
    p = paced()
    assert p.advance(1.0) == 110 * S
    assert p.advance(1.5) == 115 * S


def test_time_waits_for_the_slowest_fresh_acknowledger():
    p = paced()
    p.ack("fast", 100 * S, 0.0)
    p.ack("slow", 100 * S, 0.0)
    assert p.advance(0.1) == 101 * S  # within the lag (0.2 s x 10 = 2 s of sim time)
    p.ack("fast", 101 * S, 0.1)
    assert p.advance(0.5) == 102 * S  # held: "slow" is still at 100 s
    assert p.slowest(0.5) == ("slow", 100 * S)
    assert p.held_s > 0
    p.ack("slow", 102 * S, 0.6)
    p.ack("fast", 102 * S, 0.6)
    assert p.advance(0.7) == 104 * S  # 2 s past them, the lag allows no more


def test_a_silent_service_stops_holding_time_and_time_never_goes_back():
    p = paced()
    p.ack("gone", 100 * S, 0.0)
    assert p.advance(0.9) == 102 * S  # held at 100 s + 2 s
    assert p.advance(1.2) > 102 * S  # "gone" was last heard 1.2 s ago: ignored
    now = p.now_ns
    p.ack("late", 50 * S, 1.2)  # a service far behind cannot pull time backwards
    assert p.advance(1.3) == now


def test_a_service_clock_stands_still_with_a_held_clock():
    """Ticks that repeat one stamp (the paced clock waiting) must not let a service's clock
    creep ahead by an extrapolation per tick."""
    import time

    from shared.clock import SimClock

    clock = SimClock(horizon_s=0.02)
    for _ in range(10):
        clock.on_tick(100 * S, speed=10.0)
        time.sleep(0.03)  # past the horizon: each extrapolates the full 0.2 s of sim time
        now = clock.now_ns()
    assert 100 * S <= now <= 100 * S + 0.2 * S + 1


def test_the_lag_is_capped_in_sim_time_too():
    p = paced(speed=20.0, max_lag_wall_s=0.15, max_lag_s=1.5)  # 3 s at 20x, capped at 1.5 s
    p.ack("slow", 100 * S, 0.0)
    assert p.advance(0.5) == 101.5 * S
