"""The control lease state machine: acquire, hand-over, release, stale holders, and every
station settling on one holder whatever order the states arrive in."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from services.teleop.lease import Lease
from shared.messages.teleop import LeaseState, outranks


def test_acquire_hand_over_release():
    a, b = Lease("a", timeout_s=2.0), Lease("b", timeout_s=2.0)
    assert a.vacant(0.0) and not a.mine
    ch = a.acquire(100, "start")
    assert ch is not None and ch.gained and a.mine and a.state.epoch == 1
    assert b.on_state(a.message(101), 0.1).text == "a has control (start)"
    assert not b.vacant(1.0) and b.vacant(2.2)  # a silent for longer than the timeout
    b.on_state(a.message(102), 2.0)
    assert not b.vacant(3.9)
    # b asks, a hands over: epoch 2, previous a
    ch = a.hand_over("b", 200, "taken over by b")
    assert ch.lost and ch.text == "control passed to b (taken over by b)"
    assert not a.mine and a.state.epoch == 2 and a.state.previous == "a"
    ch = b.granted("b", 2, 201, "taken over by b", 4.0)
    assert ch.gained and b.mine and b.state.previous == "a"
    # a's own published state arriving later changes nothing more
    assert b.on_state(a.message(202), 4.1) is None
    ch = b.release(300, "done")
    assert ch.lost and b.state.holder == "" and b.state.epoch == 3
    a.on_state(b.message(301), 5.0)
    assert a.vacant(5.0) and a.state.epoch == 3


def test_a_stale_view_never_wins():
    a, b = Lease("a"), Lease("b")
    a.acquire(1, "x")
    b.on_state(a.message(2), 0.0)
    a.hand_over("b", 3, "to b")
    b.granted("b", 2, 4, "to b", 0.1)
    old = LeaseState(holder="a", epoch=1, publisher="a")
    assert b.on_state(old, 0.2) is None and b.mine
    assert outranks(b.state, old) and not outranks(old, b.state)


def test_simultaneous_acquire_resolves_to_one_holder():
    a, b = Lease("a"), Lease("b")
    a.acquire(1, "x")
    b.acquire(1, "y")  # both at epoch 1
    ch_b = b.on_state(a.message(2), 0.0)
    assert a.on_state(b.message(2), 0.0) is None  # a keeps it: "a" < "b"
    assert ch_b.lost and b.holder == "a" and a.mine
    # a holder beats a release at the same epoch
    c = Lease("c")
    c.on_state(LeaseState(holder="", epoch=5, publisher="x"), 0.0)
    c.on_state(LeaseState(holder="z", epoch=5, publisher="z"), 0.0)
    assert c.holder == "z"


def test_granted_with_an_older_epoch_is_ignored():
    b = Lease("b")
    b.on_state(LeaseState(holder="c", epoch=4, publisher="c"), 0.0)
    assert b.granted("b", 3, 1, "late reply", 0.1) is None and b.holder == "c"


ops = st.lists(
    st.tuples(
        st.sampled_from("abc"),
        st.sampled_from(["acquire", "handover", "release", "deliver"]),
        st.sampled_from("abc"),
    ),
    max_size=30,
)


@settings(max_examples=150, deadline=None)
@given(ops, st.randoms(use_true_random=False))
def test_every_station_ends_on_the_same_holder(script, rng):
    """Stations act on their own views while states travel in any order; once every state has
    reached everyone, they agree (no two stations both think they drive)."""
    stations = {n: Lease(n) for n in "abc"}
    inbox: list[tuple[str, LeaseState]] = []  # (to, state) in flight
    sent: list[LeaseState] = []
    stamp = 0

    def broadcast(frm: str) -> None:
        msg = stations[frm].message(stamp)
        sent.append(msg)
        inbox.extend((to, msg) for to in "abc" if to != frm)

    for who, op, other in script:
        stamp += 1
        s = stations[who]
        if op == "acquire" and s.vacant(1e9):
            s.acquire(stamp, "go")
            broadcast(who)
        elif op == "handover" and s.mine and other != who:
            s.hand_over(other, stamp, "to " + other)
            broadcast(who)
        elif op == "release" and s.mine:
            s.release(stamp, "done")
            broadcast(who)
        elif op == "deliver" and inbox:
            to, msg = inbox.pop(rng.randrange(len(inbox)))
            stations[to].on_state(msg, 0.0)
    for to, msg in inbox:  # everything arrives in the end, in some order
        stations[to].on_state(msg, 0.0)
    for frm in "abc":  # and each station's final word reaches the others
        for to in "abc":
            if to != frm:
                stations[to].on_state(stations[frm].message(stamp), 0.0)
    holders = {s.holder for s in stations.values()}
    assert len(holders) == 1, holders
    assert sum(s.mine for s in stations.values()) <= 1
