"""The lockstep clock's pure parts: the participant's inbox and timers, the clock's barrier,
and one participant's step on a real asyncio loop (no Zenoh: a step is loop-local)."""

import asyncio

import pytest

from shared.clock import SimClock
from shared.runtime.lockstep import (
    Inbox,
    Participant,
    Timers,
    decode_stamp,
    encode_stamp,
    format_participants,
    parse_participants,
    phase_of,
)
from sim.clock.lockstep import Barrier

S = 1_000_000_000


def test_a_stamp_names_the_step_and_the_sender():
    assert decode_stamp(encode_stamp(42, 1, "perception")) == ((42, 1), "perception")
    assert decode_stamp(None) is None and decode_stamp(b"\x01") is None


def test_inputs_wait_for_the_step_after_theirs_and_come_in_a_fixed_order():
    inbox, got = Inbox(), []
    # arrival order differs from publication order: the inbox sorts by (step, sender, seq)
    inbox.put((5, 1), "vehicle", got.append, "v5s")
    inbox.put((5, 0), "sim.vehicle", got.append, "sv5")
    inbox.put((4, 1), "perception", got.append, "p4s")
    inbox.put((5, 1), "camera", got.append, "c5s")
    for fn, args in inbox.due((5, 1)):  # the service phase of tick 5
        fn(*args)
    assert got == ["p4s", "sv5"]  # the same tick's sim phase is before it; its own is not
    got.clear()
    for fn, args in inbox.due((6, 0)):
        fn(*args)
    assert got == ["c5s", "v5s"] and len(inbox) == 0


def test_one_senders_inputs_come_by_key_whatever_order_they_were_published_in():
    got = []
    for order in (("image", "calibration"), ("calibration", "image")):
        inbox = Inbox()
        for key in order:
            inbox.put((20, 1), "camera_top", got.append, key, key=key)
        inbox.put((20, 1), "camera_top", got.append, "image2", key="image")
        for fn, args in inbox.due((21, 1)):
            fn(*args)
    first, second = got[:3], got[3:]
    assert first[0] == second[0] == "calibration" and first[1:] == ["image", "image2"]
    assert second[1:] == ["image", "image2"]  # one key's samples keep their order


def test_an_outside_sender_counts_at_the_next_step():
    inbox, got = Inbox(), []
    inbox.due((3, 1))
    inbox.put(None, "", got.append, "cli")
    inbox.put((3, 1), "sequencer", got.append, "seq")
    assert [a for _, a in inbox.due((3, 1))] == []
    for fn, args in inbox.due((4, 0)):
        fn(*args)
    assert got == ["seq", "cli"]  # participants of a step first


def test_an_input_that_comes_after_its_step_began_is_counted_late():
    inbox = Inbox()
    inbox.put((7, 1), "vehicle", print, "in time")
    inbox.due((8, 0))
    inbox.put((8, 0), "sim.arm", print, "same step: for the next one")
    assert inbox.late == 0
    inbox.put((7, 1), "vehicle", print, "after the tick that followed it")
    assert inbox.late == 1


def test_timers_fire_in_due_order_and_skip_cancelled_ones():
    loop = asyncio.new_event_loop()
    try:
        timers = Timers()
        futs = [loop.create_future() for _ in range(3)]
        timers.add(3 * S, futs[0])
        timers.add(1 * S, futs[1])
        timers.add(2 * S, futs[2])
        futs[2].cancel()
        assert timers.fire(2 * S) == 1 and futs[1].done() and not futs[0].done()
        assert timers.next_due_ns() == 3 * S
    finally:
        loop.close()


def test_the_barrier_waits_for_expected_and_joined_members_and_a_dead_one_holds_time():
    b = Barrier(parse_participants("sim:sim.vehicle,service:vehicle"))
    assert b.waiting(0, "sim") == ["sim.vehicle"] and b.waiting(0, "service") == ["vehicle"]
    b.joined("perception", "service")
    b.ack("vehicle", 0, "service")
    assert b.waiting(0, "service") == ["perception"]
    b.ack("perception", 0, "service")
    assert b.waiting(0, "service") == []
    b.left("vehicle")  # killed: expected, so still waited for (the dive pauses)
    assert b.waiting(1, "service") == ["perception", "vehicle"]
    b.left("perception")  # not expected: no longer holds time
    assert b.waiting(1, "service") == ["vehicle"]


def test_participant_lists_round_trip_and_bad_ones_are_named():
    members = [("sim.vehicle", "sim"), ("vehicle", "service")]
    assert parse_participants(format_participants(members)) == dict(members)
    with pytest.raises(ValueError, match="bad item 'vehicle'"):
        parse_participants("vehicle")
    assert phase_of("sim.camera") == "sim" and phase_of("perception") == "service"


def test_a_step_runs_inputs_timers_and_executor_work_before_it_acknowledges():
    async def main():
        loop = asyncio.get_running_loop()
        acks, log = [], []
        clock = SimClock()
        p = Participant(loop, "test", "service", lambda tick, phase: acks.append((tick, log[:])))
        clock.lockstep = p

        async def component():
            log.append(("start", clock.now()))
            await clock.sleep(0.1)
            log.append(("woke", clock.now()))
            value = await loop.run_in_executor(None, sum, [1, 2, 3])  # counted: waited for
            log.append(("job", value))

        p.inbox.put((0, 0), "sim.x", log.append, ("input", 0))
        # as the runtime does: the first tick sets the time, then the component starts
        p.on_tick(0, 10 * S, "service", clock.set_lockstep_time)
        p.on_tick(0, 10 * S, "sim", clock.set_lockstep_time)  # the other phase: ignored
        await asyncio.sleep(0)
        task = asyncio.ensure_future(component())
        p.component_started()
        while len(acks) < 1:
            await asyncio.sleep(0.001)
        assert acks[0] == (0, [("input", 0), ("start", 10.0)])
        p.on_tick(1, 10 * S + S // 20, "service", clock.set_lockstep_time)  # 50 ms: not yet
        while len(acks) < 2:
            await asyncio.sleep(0.001)
        assert ("woke", 10.05) not in acks[1][1]
        p.on_tick(2, 10 * S + S // 10, "service", clock.set_lockstep_time)
        while len(acks) < 3:
            await asyncio.sleep(0.001)
        assert acks[2] == (2, [("input", 0), ("start", 10.0), ("woke", 10.1), ("job", 6)])
        p.on_tick(2, 10 * S + S // 10, "service", clock.set_lockstep_time)  # a repeat
        while len(acks) < 4:
            await asyncio.sleep(0.001)
        assert acks[3][0] == 2  # acknowledged again, not stepped again
        await task

    asyncio.run(main())
