"""The arm demo's retries after a driver link outage are bounded in time, not in number.

A single 63 ms read-back outage used to spend all of the demo's retries: the last
manipulator/state from before the outage still allowed motion, so each retry went out at once,
was refused again for the same outage, and three refusals ended the experiment. The Rig's retry
logic (services/manipulator/experiments.py) is driven here by a feed of manipulator states and a
step that is refused while the link is down, without a bus.
"""

from __future__ import annotations

import threading
import time

from services.manipulator.experiments import Rig
from shared.bus import CommandRejected
from shared.messages import ArmState

REFUSAL = "driver link handshaking: motion refused until it is back"


class Feed:
    """manipulator/state every 5 ms; the link down from ``down()`` for ``outage_s``."""

    def __init__(self, rig: Rig) -> None:
        self.rig, self.stamp_ns, self.until = rig, 0, 0.0
        self.stop = threading.Event()
        self.publish(True)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    @property
    def link_down(self) -> bool:
        return time.monotonic() < self.until

    def down(self, outage_s: float) -> None:
        self.until = time.monotonic() + outage_s

    def publish(self, allowed: bool) -> None:
        self.stamp_ns += 5_000_000
        self.rig.state = ArmState(stamp_ns=self.stamp_ns, motion_allowed=allowed,
                                  refuse_reason="" if allowed else REFUSAL)  # fmt: skip

    def _run(self) -> None:
        while not self.stop.wait(0.005):
            self.publish(not self.link_down)


def step(rig: Rig, feed: Feed) -> int:
    """A step done the way Rig.goto does it; returns how many times it was refused."""
    refused = 0
    while True:
        try:
            if feed.link_down:
                raise CommandRejected("manipulator/cmd/goto", REFUSAL)
            return refused
        except CommandRejected as exc:
            refused += 1
            if not rig.link_dropped(exc):
                raise


def test_one_short_readback_outage_costs_one_retry_however_many_refusals():
    rig = Rig(bus=None, truth=False)
    feed = Feed(rig)
    try:
        refusals = []
        for _ in range(5):  # five outages of 63 ms, each caught by a step
            time.sleep(0.02)  # a state that allows motion is the newest when the outage starts
            feed.down(0.063)
            refusals.append(step(rig, feed))  # the step is done in the end
        # each outage waited out, not retried in a burst (2: a state computed just before the
        # outage began may still be published after the refusal)
        assert all(1 <= n <= 2 for n in refusals), refusals
        assert rig.link_drops == sum(refusals)
        assert rig.link_wait_s < rig.link_retry_s
    finally:
        feed.stop.set()


def test_a_link_that_stays_down_ends_the_step_once_the_time_is_spent():
    rig = Rig(bus=None, truth=False, link_retry_s=0.3)
    feed = Feed(rig)
    try:
        feed.down(3600.0)
        try:
            step(rig, feed)
        except CommandRejected as exc:
            assert exc.reason == REFUSAL
        else:
            raise AssertionError("a link that never came back was waited out")
        assert rig.link_drops == 0 and rig.link_wait_s >= 0.3
    finally:
        feed.stop.set()


def test_other_refusals_are_not_retried():
    rig = Rig(bus=None, truth=False)
    exc = CommandRejected("manipulator/cmd/goto", "arm point unreachable")
    assert not rig.link_dropped(exc) and rig.link_wait_s == 0.0
