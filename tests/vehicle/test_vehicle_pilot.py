"""Pilot input in the pure core: the control lease decision (whose input may drive), send on
change, and input age judged on the wall clock."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.vehicle.core import CoreSettings, VehicleCore
from services.vehicle.lease import PilotLease, may_drive, supersedes
from services.vehicle.motion import NEUTRAL, Axes, PilotInput
from shared.messages.teleop import LeaseState, outranks
from tests.vehicle.mav import Autopilot


def lease(holder: str, epoch: int, reason: str = "") -> LeaseState:
    return LeaseState(holder=holder, epoch=epoch, reason=reason, publisher=holder or "x")


# -- the decision ---------------------------------------------------------------------------
def test_may_drive_anyone_until_a_lease_is_seen_then_only_its_holder():
    assert may_drive(None, "a") and may_drive(None, "")
    assert may_drive(lease("a", 3), "a")
    assert not may_drive(lease("a", 3), "b") and not may_drive(lease("a", 3), "")
    assert not may_drive(lease("", 4), "a") and not may_drive(lease("", 4), "")  # released


def test_supersedes_by_rank_or_when_the_kept_state_lapsed():
    kept = lease("a", 5)
    assert supersedes(kept, None, -math.inf, 0.0, 2.0)
    assert supersedes(lease("b", 6), kept, 10.0, 10.1, 2.0)
    assert not supersedes(lease("b", 4), kept, 10.0, 11.9, 2.0)
    assert not supersedes(lease("b", 5), kept, 10.0, 10.1, 2.0)  # tie: the smaller id wins
    assert supersedes(lease("b", 1), kept, 10.0, 12.1, 2.0)  # lapsed: a station restarted


def test_the_lease_keeps_the_highest_state_and_a_republication_keeps_it_alive():
    pl = PilotLease(lapse_s=2.0)
    assert pl.holder is None and pl.allows("anyone")
    assert pl.on_state(lease("a", 1, "a started"), 0.0) == (
        "control lease: a drives now (epoch 1) (a started)"
    )
    assert pl.on_state(lease("b", 0), 0.5) is None and pl.holder == "a"  # older
    for t in (1.5, 3.0, 4.5):  # a republishes at (less than) 2 Hz: never lapses
        assert pl.on_state(lease("a", 1), t) is None
    assert pl.on_state(lease("c", 0), 6.0) is None and pl.holder == "a"
    assert pl.on_state(lease("b", 2, "taken over by b"), 6.2).startswith("control lease: b")
    assert not pl.allows("a") and pl.allows("b") and pl.changes == 2
    assert pl.on_state(lease("", 3, "b stopped"), 7.0) == (
        "control lease: nobody drives now (epoch 3) (b stopped)"
    )
    assert not pl.allows("b")
    # nobody republishes a released lease; a restarted station counts epochs from 1 again
    assert pl.on_state(lease("b", 1), 8.0) is None and pl.holder == ""
    assert pl.on_state(lease("b", 1), 9.1) is not None and pl.allows("b")


states = st.builds(
    lease, st.sampled_from(["", "a", "b", "c", "boat"]), st.integers(min_value=0, max_value=6)
)


@given(st.lists(states, min_size=1, max_size=12), st.randoms(use_true_random=False))
def test_any_delivery_order_settles_on_the_state_every_station_settles_on(msgs, rnd):
    """Without lapses the kept state is the maximum by ``outranks``, whatever the order the
    states arrive in (the stations apply the same rule, so all agree on one holder)."""
    best = msgs[0]
    for m in msgs[1:]:
        if outranks(m, best):
            best = m
    shuffled = list(msgs)
    rnd.shuffle(shuffled)
    pl = PilotLease(lapse_s=100.0)
    for i, m in enumerate(shuffled):
        pl.on_state(m, i * 0.1)
    assert pl.state is not None
    assert (pl.state.epoch, pl.state.holder) == (best.epoch, best.holder)


# -- the core ---------------------------------------------------------------------------------
@pytest.fixture
def core() -> VehicleCore:
    c = VehicleCore(CoreSettings())
    c.receive(Autopilot().heartbeat(armed=True), 0.0)
    c.take_outbox()
    return c


def manual_sent(core: VehicleCore, now: float, wall: float) -> tuple[int, int, int, int]:
    core.manual_tick(now, wall)
    (msg,) = [m for m in core.take_outbox() if m.get_type() == "MANUAL_CONTROL"]
    return msg.x, msg.y, msg.z, msg.r


def test_input_from_a_station_without_the_lease_is_dropped_and_counted(core):
    assert core.on_pilot(Axes(300, 0, 500, 0), 0.0, "tool", wall=0.0) == "changed"  # no lease yet
    core.on_lease(lease("a", 1), 0.0)
    assert core.motion.pilot.fresh(0.01) is None, "input from the non-holder still in force"
    assert core.on_pilot(Axes(0, 0, 500, 900), 0.1, "b", wall=0.1) == "dropped"
    assert core.on_pilot(Axes(0, 0, 500, 900), 0.1, "", wall=0.1) == "dropped"
    assert core.pilot_dropped == 2 and core.motion.pilot.t == -math.inf
    assert manual_sent(core, 0.12, 0.12) == (0, 0, 500, 0)
    assert core.on_pilot(Axes(400, 0, 500, 0), 0.2, "a", wall=0.2) == "changed"
    assert manual_sent(core, 0.21, 0.21) == (400, 0, 500, 0)


def test_a_dropped_input_does_not_release_a_hold(core):
    core.on_lease(lease("a", 1), 0.0)
    core.holds.start_heading(1.0)
    assert core.on_pilot(Axes(0, 0, 500, 800), 0.1, "b", wall=0.1) == "dropped"
    assert core.holds.heading is not None
    assert core.on_pilot(Axes(0, 0, 500, 800), 0.1, "a", wall=0.1) == "changed"
    assert core.holds.heading is None


def test_a_hand_over_forgets_the_old_holders_input_at_once(core):
    core.on_lease(lease("a", 1), 0.0)
    core.on_pilot(Axes(600, 0, 500, 0), 0.0, "a", wall=0.0)
    assert core.on_lease(lease("a", 1), 0.1) is False  # a republication
    assert core.on_lease(lease("b", 2, "taken over by b"), 0.1) is True  # send neutral now
    assert core.take_notes()[-1] == "control lease: b drives now (epoch 2) (taken over by b)"
    assert manual_sent(core, 0.11, 0.11) == (0, 0, 500, 0)  # not a's 600 for 0.45 s more
    assert core.on_pilot(Axes(600, 0, 500, 0), 0.12, "a", wall=0.12) == "dropped"
    assert core.on_pilot(Axes(0, 200, 500, 0), 0.12, "b", wall=0.12) == "changed"
    assert core.on_lease(lease("b", 3), 0.2) is False  # same holder, new epoch: keep b's input
    assert manual_sent(core, 0.21, 0.21) == (0, 200, 500, 0)


def test_on_pilot_says_when_the_input_in_force_changed():
    p = PilotInput(stale_s=0.45)
    assert p.update(Axes(100, 0, 500, 0), 0.0)
    assert not p.update(Axes(100, 0, 500, 0), 0.04)
    assert p.update(Axes(120, 0, 500, 0), 0.08)
    assert p.update(Axes(120, 0, 500, 0), 1.0)  # the same axes after going stale: in force again
    assert p.update(NEUTRAL, 1.02) and not p.update(NEUTRAL, 1.06)
    assert p.expires == pytest.approx(1.06 + 0.45)


def test_input_age_is_judged_on_the_wall_clock_not_the_service_clock(core):
    """At 10x sim speed a 25 Hz wall stream is 0.4 s of sim time apart: still fresh."""
    wall, now = 100.0, 5000.0
    for _ in range(20):
        core.on_pilot(Axes(500, 0, 500, 0), now, "a", wall=wall)
        last = wall
        for _ in range(10):
            now += 0.04  # the 25 Hz tick in sim time...
            wall += 0.004  # ...is 4 ms of wall time
            assert manual_sent(core, now, wall) == (500, 0, 500, 0)
    # and the other way round: sim time stopped (paused), wall time goes on: neutral
    assert manual_sent(core, now, last + 0.449) == (500, 0, 500, 0)
    assert manual_sent(core, now, last + 0.45) == (0, 0, 500, 0)
