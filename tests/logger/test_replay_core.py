"""Replay timing core, keys, clock mapping and QoS lookup (pure, a fake clock)."""

import pytest

from services.logger.keys import parse
from services.logger.replay import ClockMap, Timeline, check_rate, next_rate, qos_class

MS = 1_000_000
S = 1_000_000_000


class FakeClock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def test_timeline_maps_log_time_to_wall_time_and_reanchors_without_jumps():
    clock = FakeClock()
    tl = Timeline(100 * S, rate=2.0, now_ns=clock)
    assert tl.due_wall(102 * S) == 1 * S  # 2 s of log at 2x: due in 1 s
    clock.t = 500 * MS
    assert tl.position() == 101 * S
    tl.pause()
    clock.t = 10 * S
    assert tl.position() == 101 * S  # paused: frozen
    tl.resume()
    assert tl.position() == 101 * S and tl.due_wall(102 * S) == 10 * S + 500 * MS
    tl.set_rate(0.5)
    clock.t += 1 * S
    assert tl.position() == 101 * S + 500 * MS
    tl.seek(100 * S)
    assert tl.position() == 100 * S
    # absolute deadlines: 10 minutes of messages at rate 1 never drift
    tl = Timeline(0, rate=1.0, now_ns=clock)
    base = clock.t
    assert all(tl.due_wall(k * 10 * MS) - base == k * 10 * MS for k in range(0, 60_001, 997))


def test_rates_are_bounded_and_step_along_a_ladder():
    assert check_rate(0.1) == 0.1 and check_rate(50) == 50
    for bad in (0.09, 51, 0):
        with pytest.raises(ValueError, match="outside 0.1..50"):
            check_rate(bad)
    assert next_rate(1.0, True) == 2.0 and next_rate(1.0, False) == 0.5
    assert next_rate(50.0, True) == 50.0 and next_rate(0.1, False) == 0.1
    assert next_rate(3.0, True) == 4.0 and next_rate(3.0, False) == 2.0


def test_keys_parse_arrows_space_and_split_escape_sequences():
    assert parse(b" \x1b[C\x1b[A\x1b[Bq") == (["toggle", "step", "faster", "slower", "quit"], b"")
    assert parse(b"x \x1b[") == (["toggle"], b"\x1b[")
    assert parse(b"\x1b[" + b"C") == (["step"], b"")
    assert parse(b"\x1bOC") == (["step"], b"")
    assert parse(b"zz") == ([], b"")


def test_clock_map_follows_the_recorded_sim_clock():
    # a simulation at 10x: 1 s of log is 10 s of sim time
    cm = ClockMap([0, 1 * S, 2 * S], [1000 * S, 1010 * S, 1020 * S], [10.0, 10.0, 10.0])
    assert cm.recorded and cm.stamp(500 * MS) == 1005 * S and cm.speed(S) == 10.0
    assert cm.stamp(3 * S) == 1030 * S and cm.stamp(-1 * S) == 990 * S
    wall = ClockMap([], [], [])
    assert not wall.recorded and wall.stamp(123) == 123 and wall.speed(0) == 1.0


def test_qos_comes_from_the_topic_table():
    assert qos_class("seapick/rov1/camera/top/image") == "video"
    assert qos_class("seapick/rov1/vehicle/telemetry") == "telemetry"
    assert qos_class("seapick/rov1/vehicle/mavlink") == "log"
    assert qos_class("seapick/rov1/nothing/here") == "log"
    assert qos_class("blueos/x") == "log"


def test_the_timeline_starts_only_once_the_reader_is_ahead():
    """A slow first read (opening a file, decompressing its first chunk) must not make the
    first messages late: the position stays at the start until the reader is ahead."""
    import threading

    from services.logger.logfile import LogMessage
    from services.logger.replay import Player, Prefetch

    clock = FakeClock()
    opened = threading.Event()
    msgs = [LogMessage(None, 5 * S + i * MS, 0, i, b"{}", 0) for i in range(3)]

    def slow_pass():
        opened.wait(30.0)
        yield from msgs

    prefetch = Prefetch(slow_pass, loop=False)
    tl = Timeline(5 * S, rate=1.0, now_ns=clock)
    sent: list[int] = []
    player = Player(prefetch, tl, 5 * S, lambda m: sent.append(m.sequence), 6 * S)
    thread = threading.Thread(target=player.run, daemon=True)
    thread.start()
    clock.t = 3 * S  # the reader still opening: 3 s of wall time pass
    assert player.position() == 5 * S and not sent  # not started: nothing due yet
    opened.set()  # ready (the pass is read): anchored at the start, then played
    thread.join(30.0)
    assert sent == [0, 1, 2] and player.stats.published == 3


def test_a_full_reader_waits_until_drained_below_half():
    """Once the read-ahead is full the reader resumes only below half of it, in a burst: one
    message taken must not wake the reader (and hand it the GIL) for every message played."""
    import threading

    from services.logger.logfile import LogMessage
    from services.logger.replay import Prefetch
    from tests.foundation.stack import wait_for

    read: list[int] = []

    def one_pass():
        for i in range(100):
            read.append(i)
            yield LogMessage(None, i * MS, 0, i, b"{}", 0)

    prefetch = Prefetch(one_pass, loop=False, max_items=10)
    try:
        wait_for(lambda: len(read) == 11, 30.0, what="the read-ahead full, one more read")
        assert prefetch.get().sequence == 0
        threading.Event().wait(0.3)  # the reader had every chance to refill one
        assert len(read) == 11  # 9 held: above half, the reader still waits
        for seq in range(1, 5):
            assert prefetch.get().sequence == seq
        # 5 held: the reader refills to 10 (and reads the next one it then waits with)
        wait_for(lambda: len(read) == 16, 30.0, what="the reader's refill burst")
        assert [prefetch.get().sequence for _ in range(100 - 5)] == list(range(5, 100))
        assert prefetch.get() is None  # the end of the pass
    finally:
        prefetch.close()
