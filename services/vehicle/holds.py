"""The depth/altitude and heading holds the service streams, and the requests waiting on them.

A hold lasts until released or replaced, or until the vehicle disarms or leaves the mode whose
controller uses the target (ALT_HOLD): the service never switches modes on its own, so a
failsafe's SURFACE wins. Pure: ``stream`` returns the messages due now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from services.vehicle import ardusub, mapping
from services.vehicle.commands import Ticket
from services.vehicle.setpoints import DepthHold, HeadingHold, Periodic, Settle
from services.vehicle.state import VehicleState, wrap_2pi


@dataclass
class HoldWaiter:
    """A hold request (``wait``) waiting for its target to be reached."""

    ticket: Ticket
    kind: str  # "depth" or "heading"
    settle: Settle
    deadline: float


class Holds:
    def __init__(self, depth_rate_hz: float, heading_rate_hz: float, settle_s: float) -> None:
        self.depth: DepthHold | None = None
        self.heading: HeadingHold | None = None
        self.waiters: list[HoldWaiter] = []
        self.settle_s = settle_s
        self._depth_timer = Periodic(1.0 / depth_rate_hz)
        self._heading_timer = Periodic(1.0 / heading_rate_hz)

    # -- starting and ending -------------------------------------------------------------
    def start_depth(self, hold: DepthHold) -> None:
        self.end_waiters("depth", "replaced by a new depth target")
        self.depth = hold
        self._depth_timer.reset()  # the first target goes out at once

    def start_heading(self, heading_rad: float) -> None:
        self.end_waiters("heading", "replaced by a new heading target")
        self.heading = HeadingHold(wrap_2pi(heading_rad))
        self._heading_timer.reset()

    def ticket(
        self, kind: str, detail: str, wait: bool, tolerance: float, timeout_s: float, now: float
    ) -> Ticket:
        """Answered now, or (``wait``) once the target is reached or at the timeout."""
        ticket = Ticket(f"hold_{kind}")
        if not wait:
            ticket.settle("accepted", detail)
        else:
            self.waiters.append(
                HoldWaiter(ticket, kind, Settle(tolerance, self.settle_s), now + timeout_s)
            )
        return ticket

    def release(self, depth: bool, heading: bool, why: str = "released") -> list[str]:
        done = []
        if depth and self.depth is not None:
            self.depth = None
            self.end_waiters("depth", why)
            done.append("depth")
        if heading and self.heading is not None:
            self.heading = None
            self.end_waiters("heading", why)
            done.append("heading")
        return done

    def end_waiters(self, kind: str | None, reason: str) -> None:
        for w in [w for w in self.waiters if kind is None or w.kind == kind]:
            w.ticket.settle("rejected", reason)
            self.waiters.remove(w)

    # -- periodic ------------------------------------------------------------------------
    def stream(
        self, now: float, state: VehicleState, target_system: int, target_component: int
    ) -> list[Any]:
        out = []
        if self.depth is not None:
            self.depth.observe_seabed(state.seabed_depth_m(now), now)
            if self._depth_timer.due(now):
                out.append(
                    mapping.depth_target(target_system, target_component, self.depth.depth_m)
                )
        if self.heading is not None and self._heading_timer.due(now):
            out.append(
                mapping.attitude_target(target_system, target_component, self.heading.heading_rad)
            )
        return out

    def check(self, state: VehicleState) -> list[str]:
        """End the holds the vehicle no longer obeys; returns what ended and why."""
        notes = []
        for kind, modes in (
            ("depth", ardusub.DEPTH_HOLD_MODES),
            ("heading", ardusub.ATTITUDE_TARGET_MODES),
        ):
            if (self.depth if kind == "depth" else self.heading) is None:
                continue
            why = "" if state.armed else "the vehicle disarmed"
            if not why and state.custom_mode not in modes:
                why = f"the mode changed to {state.mode}"
            if why:
                self.release(kind == "depth", kind == "heading", f"{kind} hold ended: {why}")
                notes.append(f"{kind} hold ended: {why}")
        return notes

    def check_waiters(self, now: float, state: VehicleState) -> None:
        for w in list(self.waiters):
            progress = self._progress(w.kind, now, state)
            if progress is None:
                continue
            error, target, shown = progress
            if w.settle.update(error, now):
                w.ticket.settle("accepted", f"reached {target} ({shown})")
                self.waiters.remove(w)
            elif now >= w.deadline:
                w.ticket.settle(
                    "timeout",
                    f"not within ±{w.settle.tolerance:g} of {target} in time "
                    f"({shown}); the hold stays",
                )
                self.waiters.remove(w)

    def _progress(
        self, kind: str, now: float, state: VehicleState
    ) -> tuple[float | None, str, str] | None:
        """(error, target text, measurement text) of a hold."""
        if kind == "depth" and self.depth is not None:
            depth, alt = state.depth_m(now), state.altitude_m(now)
            shown = f"depth {depth:.2f} m" if depth is not None else "no depth"
            if self.depth.altitude_m is None:
                return self.depth.error(depth, alt), f"{self.depth.depth_m:.2f} m", shown
            shown += f", altitude {alt:.2f} m" if alt is not None else ", no altitude"
            return (
                self.depth.error(depth, alt),
                f"{self.depth.altitude_m:.2f} m above the seabed",
                shown,
            )
        if kind == "heading" and self.heading is not None:
            yaw = state.yaw_rad(now)
            heading = wrap_2pi(yaw) if yaw is not None else None
            shown = (
                f"heading {math.degrees(heading):.1f} deg" if heading is not None else "no heading"
            )
            return (
                self.heading.error(heading),
                f"heading {math.degrees(self.heading.heading_rad):.1f} deg",
                shown,
            )
        return None
