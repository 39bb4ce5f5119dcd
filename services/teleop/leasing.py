"""The control lease on the bus: this station's ``Lease`` (pure, services/teleop/lease.py)
wired to ``teleop/lease`` (the state), ``teleop/<station>/lease`` (requests to this station)
and the hand-over request it sends to the holder when it takes control."""

from __future__ import annotations

import time
from collections.abc import Callable

from services.teleop.lease import Change, Lease
from shared.bus import Bus, CommandFailed, CommandTimeout, CommandUnavailable, Reject
from shared.clock import Clock
from shared.messages.teleop import LeaseReply, LeaseRequest, LeaseState
from shared.topics import topic

LEASE = topic("teleop/lease")
LEASE_CMD = topic("teleop/{station}/lease")
HANDOVER_TIMEOUT_S = 2.0


class LeaseAgent:
    """``on_change(change)`` is called for every change of holder this station sees (the
    service goes neutral when ``change.lost``); ``on_state(state)`` for every state it has."""

    def __init__(
        self,
        bus: Bus,
        clock: Clock,
        station: str,
        timeout_s: float,
        on_change: Callable[[Change], None],
        on_state: Callable[[LeaseState], None],
    ) -> None:
        self.bus, self.clock, self.station = bus, clock, station
        self.lease = Lease(station, timeout_s)
        self._on_change, self._on_state = on_change, on_state

    @property
    def mine(self) -> bool:
        return self.lease.mine

    @property
    def holder(self) -> str:
        return self.lease.holder

    def serve(self) -> None:
        self.bus.subscribe(LEASE, self.heard)
        self.bus.serve(LEASE_CMD, self.on_request, station=self.station)

    def publish(self) -> None:
        msg = self.lease.message(self.clock.now_ns())
        self._on_state(msg)
        self.bus.publish(LEASE, msg)

    def apply(self, change: Change | None, publish: bool = True) -> None:
        if change is not None:
            self._on_state(self.lease.state)
            self._on_change(change)
        if publish:
            self.publish()

    def heard(self, msg: LeaseState) -> None:
        """Another station's state."""
        change = self.lease.on_state(msg, time.monotonic())
        self.apply(change, publish=False)
        if change is None and self.lease.mine and msg.holder != self.station:
            self.publish()  # someone has an older view: tell them at once

    def _reply(self, detail: str) -> LeaseReply:
        s = self.lease.state
        return LeaseReply(
            stamp_ns=self.clock.now_ns(), holder=s.holder, epoch=s.epoch, detail=detail
        )

    def acquire_if_vacant(self, reason: str) -> bool:
        if self.lease.mine or not self.lease.vacant(time.monotonic()):
            return False
        self.apply(self.lease.acquire(self.clock.now_ns(), reason))
        return True

    def release(self, reason: str) -> None:
        if self.lease.mine:
            self.apply(self.lease.release(self.clock.now_ns(), reason))

    async def take(self, reason: str = "") -> LeaseReply:
        """This station takes control: a vacant lease at once, else by asking the holder.
        Raises ``Reject`` with the reason when it cannot."""
        if self.lease.mine:
            return self._reply("this station already holds the lease")
        why = reason or f"requested at {self.station}"
        if not self.lease.vacant(time.monotonic()):
            holder = self.lease.holder
            try:
                reply = await self.bus.arequest(
                    LEASE_CMD,
                    LeaseRequest(action="handover", requester=self.station, reason=why),
                    timeout=HANDOVER_TIMEOUT_S,
                    station=holder,
                )
            except (CommandUnavailable, CommandTimeout) as exc:
                if not self.lease.vacant(time.monotonic()):
                    raise Reject(
                        f"the holder {holder} does not answer ({exc.reason}) but is still heard; try again"
                    ) from None
            except CommandFailed as exc:
                raise Reject(f"{holder} refused the hand-over: {exc.reason}") from None
            else:
                now = time.monotonic()
                reason = reply.detail or f"handed over by {holder}"
                self.apply(
                    self.lease.granted(reply.holder, reply.epoch, self.clock.now_ns(), reason, now)
                )
                if self.lease.mine:
                    return self._reply(f"handed over by {holder}")
                raise Reject(
                    f"{holder} answered, but the lease is now {reply.holder or 'nobody'}'s"
                )
        self.apply(self.lease.acquire(self.clock.now_ns(), why))
        return self._reply("acquired (the lease was vacant)")

    async def on_request(self, req: LeaseRequest) -> LeaseReply:
        """A request to this station (``teleop/<station>/lease``)."""
        if req.action == "take":
            return await self.take(req.reason or f"asked by {req.requester}")
        if not self.lease.mine:
            raise Reject(
                f"{self.station} does not hold the lease ({self.lease.holder or 'nobody'} does)"
            )
        now_ns = self.clock.now_ns()
        if req.action == "handover":
            why = f"taken over by {req.requester}" + (f": {req.reason}" if req.reason else "")
            self.apply(self.lease.hand_over(req.requester, now_ns, why))
        else:
            self.apply(
                self.lease.release(
                    now_ns, f"released ({req.reason or 'asked by ' + req.requester})"
                )
            )
        return self._reply(self.lease.state.reason)
