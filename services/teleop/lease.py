"""The control lease as one station sees it. Pure: every call takes ``now`` (s) and stamps.

Only the holder streams ``vehicle/manual``. The holder publishes its ``LeaseState`` at 2 Hz;
a station takes a vacant lease (nobody, or a holder silent for ``timeout_s``) by itself, and
an occupied one only through a hand-over request the holder answers (and shows). Epochs only
grow, so every station settles on the same holder: the highest epoch wins; on a tie (two
stations acquiring at once) a holder beats none and the smaller station id wins.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.messages.teleop import LeaseState, outranks


@dataclass
class Change:
    """A change of holder this station should tell the operator about."""

    text: str
    lost: bool = False  # this station no longer drives
    gained: bool = False


class Lease:
    def __init__(self, station: str, timeout_s: float = 2.0) -> None:
        self.station = station
        self.timeout_s = timeout_s
        self.state = LeaseState(publisher=station)
        self.heard_at: float | None = None  # when the holder was last heard (others only)

    @property
    def holder(self) -> str:
        return self.state.holder

    @property
    def mine(self) -> bool:
        return self.state.holder == self.station

    def vacant(self, now: float) -> bool:
        """Nobody holds it, or its holder has been silent for ``timeout_s``."""
        if not self.state.holder:
            return True
        if self.mine:
            return False
        return self.heard_at is None or now - self.heard_at > self.timeout_s

    def _set(self, new: LeaseState) -> Change | None:
        old = self.state
        self.state = new
        if new.holder == old.holder:
            return None
        if old.holder == self.station:
            who = new.holder or "nobody"
            why = f" ({new.reason})" if new.reason else ""
            return Change(f"control passed to {who}{why}", lost=True)
        if new.holder == self.station:
            return Change(f"control taken ({new.reason or 'lease acquired'})", gained=True)
        return Change(
            f"{new.holder or 'nobody'} has control" + (f" ({new.reason})" if new.reason else "")
        )

    def on_state(self, msg: LeaseState, now: float) -> Change | None:
        """A state another station published."""
        if msg.publisher == self.station:
            return None
        from_holder = bool(msg.holder) and msg.publisher == msg.holder
        if from_holder and (msg.holder == self.state.holder or outranks(msg, self.state)):
            self.heard_at = now
        if not outranks(msg, self.state):
            return None
        if msg.holder and msg.holder != msg.publisher:
            self.heard_at = now  # handed over just now: give the new holder time to speak
        return self._set(
            LeaseState(
                holder=msg.holder,
                epoch=msg.epoch,
                since_ns=msg.since_ns,
                previous=msg.previous,
                reason=msg.reason,
                publisher=self.station,
            )
        )

    def _next(self, holder: str, stamp_ns: int, reason: str) -> LeaseState:
        return LeaseState(
            stamp_ns=stamp_ns,
            holder=holder,
            epoch=self.state.epoch + 1,
            since_ns=stamp_ns,
            previous=self.state.holder,
            reason=reason,
            publisher=self.station,
        )

    def acquire(self, stamp_ns: int, reason: str) -> Change | None:
        """Take a vacant lease (the caller checked ``vacant``)."""
        return self._set(self._next(self.station, stamp_ns, reason))

    def hand_over(self, to: str, stamp_ns: int, reason: str) -> Change | None:
        """The holder gives the lease to ``to``."""
        return self._set(self._next(to, stamp_ns, reason))

    def release(self, stamp_ns: int, reason: str) -> Change | None:
        return self._set(self._next("", stamp_ns, reason))

    def granted(
        self, holder: str, epoch: int, stamp_ns: int, reason: str, now: float
    ) -> Change | None:
        """The holder's reply to our hand-over request."""
        if epoch < self.state.epoch or (epoch == self.state.epoch and self.state.holder != holder):
            return None
        self.heard_at = now
        if epoch == self.state.epoch:
            return None  # the holder's published state got here first: already adopted
        return self._set(
            LeaseState(
                stamp_ns=stamp_ns,
                holder=holder,
                epoch=epoch,
                since_ns=stamp_ns,
                previous=self.state.holder,
                reason=reason,
                publisher=self.station,
            )
        )

    def message(self, stamp_ns: int) -> LeaseState:
        s = self.state
        return LeaseState(
            stamp_ns=stamp_ns,
            holder=s.holder,
            epoch=s.epoch,
            since_ns=s.since_ns,
            previous=s.previous,
            reason=s.reason,
            publisher=self.station,
        )
