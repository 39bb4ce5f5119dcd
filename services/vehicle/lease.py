"""The control lease as the vehicle sees it: whose ``vehicle/manual`` may drive. Pure.

The surface stations (teleop) publish ``teleop/lease`` (``LeaseState``); the holder republishes
it at 2 Hz. The vehicle keeps the highest-ranked state by ``shared.messages.teleop.outranks``
(the one rule every station applies) and, once it has seen any state, obeys ``vehicle/manual``
only from that state's holder (nobody, when it is empty). A kept state nobody has republished
for ``lapse_s`` (its holder quit or froze; a released lease is never republished) is replaced by
the next state heard whatever its epoch, so a restarted station, which begins counting epochs
again, is not locked out until the vehicle restarts. Times here are wall-clock seconds.

``source`` is what the publisher wrote: Zenoh gives a subscriber no authenticated origin, so
who may publish ``vehicle/manual`` and ``teleop/lease`` at all is the router ACL's to decide
(the pilot class: the surface identity only; docs/deploy.md, "Who may do what").
"""

from __future__ import annotations

import math

from shared.messages.teleop import LeaseState, outranks


def may_drive(state: LeaseState | None, source: str) -> bool:
    """Whether pilot input from ``source`` may drive: any while no lease state has been seen,
    else only the holder's (an empty holder: nobody's)."""
    if state is None:
        return True
    return bool(state.holder) and source == state.holder


def supersedes(
    msg: LeaseState, kept: LeaseState | None, kept_heard: float, now: float, lapse_s: float
) -> bool:
    """Whether ``msg`` replaces the kept state: nothing kept, ``msg`` outranks it, or the kept
    state has lapsed (not republished for ``lapse_s``)."""
    return kept is None or outranks(msg, kept) or now - kept_heard > lapse_s


def same(a: LeaseState, b: LeaseState) -> bool:
    """The same lease (a republication): epoch and holder."""
    return a.epoch == b.epoch and a.holder == b.holder


class PilotLease:
    """The kept lease state and when it was last heard."""

    def __init__(self, lapse_s: float = 2.0) -> None:
        self.lapse_s = lapse_s
        self.state: LeaseState | None = None
        self.heard = -math.inf
        self.changes = 0  # times the holder changed

    @property
    def holder(self) -> str | None:
        """The holder (``""``: nobody), or None while no state has been seen."""
        return None if self.state is None else self.state.holder

    def on_state(self, msg: LeaseState, now: float) -> str | None:
        """Take a published state; returns a note when the holder changed."""
        kept = self.state
        if kept is not None and same(msg, kept):
            self.heard = now
            return None
        if not supersedes(msg, kept, self.heard, now, self.lapse_s):
            return None
        self.state, self.heard = msg, now
        if kept is not None and kept.holder == msg.holder:
            return None  # a new epoch, the same holder
        self.changes += 1
        who = msg.holder or "nobody"
        why = f" ({msg.reason})" if msg.reason else ""
        return f"control lease: {who} drives now (epoch {msg.epoch}){why}"

    def allows(self, source: str) -> bool:
        return may_drive(self.state, source)
