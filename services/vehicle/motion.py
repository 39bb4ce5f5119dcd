"""Who moves the vehicle: the pilot's stream, a timed move or a goto — as MANUAL_CONTROL axes.

The newest pilot input counts for ``stale_s`` (0.45 s); outside the deadband it wins over a
move/goto (and ends it). With nothing active the output is neutral. Pure.

Pilot input age is judged on ``wall`` time (the service passes ``time.monotonic()``): teleop
streams at 25 Hz of real time, so in a simulation running faster than real time sim-time ages
would make every input look stale. Everything else takes ``now``, the service clock; where no
``wall`` is given it is ``now`` (one time base, as in the unit tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from services.vehicle import ardusub
from services.vehicle.commands import Outcome, Ticket
from services.vehicle.goto import DEFAULT_GAINS, GotoController, GotoGains
from services.vehicle.state import VehicleState

ACTIVE_TAIL_S = 0.5  # manual_control="active": neutral this long after the last mover


@dataclass(frozen=True)
class Axes:
    """MANUAL_CONTROL's x, y, r in -1000..1000 and z in 0..1000 (500 neutral)."""

    x: int = 0
    y: int = 0
    z: int = 500
    r: int = 0

    def is_neutral(self, deadband: int = 0) -> bool:
        return max(abs(self.x), abs(self.y), abs(self.z - 500), abs(self.r)) <= deadband

    def as_tuple(self) -> tuple[int, int, int, int]:
        return self.x, self.y, self.z, self.r


NEUTRAL = Axes()


class PilotInput:
    """The newest pilot input (``vehicle/manual``) and when it came (wall time)."""

    def __init__(self, stale_s: float = 0.45, deadband: int = 50) -> None:
        self.stale_s, self.deadband = stale_s, deadband
        self.axes: Axes = NEUTRAL
        self.t = -math.inf
        self.source = ""

    def update(self, axes: Axes, wall: float, source: str = "") -> bool:
        """Take a sample; returns whether the input in force changed (axes, or fresh again)."""
        changed = self.fresh(wall) != axes
        self.axes, self.t, self.source = axes, wall, source
        return changed

    def forget(self, wall: float) -> bool:
        """Drop the input (its station lost the lease); returns whether one was in force."""
        was = self.fresh(wall) is not None
        self.axes, self.t, self.source = NEUTRAL, -math.inf, ""
        return was

    @property
    def expires(self) -> float:
        """When the newest input goes stale (wall time)."""
        return self.t + self.stale_s

    def fresh(self, wall: float) -> Axes | None:
        """The input if younger than ``stale_s``, else None (stale: neutral)."""
        return self.axes if wall - self.t < self.stale_s else None

    def active(self, wall: float) -> bool:
        axes = self.fresh(wall)
        return axes is not None and not axes.is_neutral(self.deadband)


class TimedMove:
    """Constant axes for a duration."""

    kind: Literal["move", "goto"] = "move"
    hold = False

    def __init__(self, axes: Axes, start: float, duration_s: float) -> None:
        self.axes_, self.start, self.duration_s = axes, start, duration_s

    def axes(self, now: float, state: VehicleState) -> Axes:
        return self.axes_ if now < self.start + self.duration_s else NEUTRAL

    def poll(self, now: float, state: VehicleState) -> Outcome | None:
        if now >= self.start + self.duration_s:
            return Outcome("accepted", f"moved for {self.duration_s:g} s")
        return None


class GotoMove:
    """Surge/sway to a local north/east position on LOCAL_POSITION_NED."""

    kind: Literal["move", "goto"] = "goto"

    def __init__(
        self,
        north_m: float,
        east_m: float,
        tolerance_m: float,
        start: float,
        timeout_s: float,
        hold: bool,
        gains: GotoGains = DEFAULT_GAINS,
        lost_s: float = 2.0,
    ) -> None:
        self.controller = GotoController(north_m, east_m, tolerance_m, gains)
        self.start, self.timeout_s, self.hold, self.lost_s = start, timeout_s, hold, lost_s
        self.reached = False
        self._last_t: float | None = None

    @property
    def target(self) -> tuple[float, float]:
        return self.controller.target

    def axes(self, now: float, state: VehicleState) -> Axes:
        yaw = state.yaw_rad(now)
        if not state.local_position_valid(now) or yaw is None:
            return NEUTRAL
        dt = 0.0 if self._last_t is None else now - self._last_t
        self._last_t = now
        pos, vel = state.position_ned_m, state.velocity_ned_m_s
        assert pos is not None and vel is not None
        x, y = self.controller.step((pos[0], pos[1]), (vel[0], vel[1]), yaw, dt)
        return Axes(x, y, 500, 0)

    def poll(self, now: float, state: VehicleState) -> Outcome | None:
        age = state.local_position_age(now)
        if age is None or age > self.lost_s:
            shown = "never received" if age is None else f"none for {age:.1f} s"
            return Outcome(
                "rejected", f"goto: lost the local position (LOCAL_POSITION_NED {shown})"
            )
        pos, vel = state.position_ned_m, state.velocity_ned_m_s
        assert pos is not None and vel is not None
        dist = self.controller.distance(pos[0], pos[1])
        if not self.reached and self.controller.arrived((pos[0], pos[1]), (vel[0], vel[1]), now):
            self.reached = True
            return Outcome("accepted", f"reached ({dist:.2f} m from the target)")
        if not self.reached and now - self.start >= self.timeout_s:
            return Outcome(
                "timeout", f"goto: not reached within {self.timeout_s:g} s ({dist:.2f} m away)"
            )
        return None


Mover = TimedMove | GotoMove


def choose(wall: float, pilot: PilotInput, mover_axes: Axes | None) -> tuple[Axes, str]:
    """The axes to send and who they come from (manual / move / goto / idle); ``wall`` is the
    time pilot input age is judged on."""
    if pilot.active(wall):
        return pilot.axes, "manual"
    if mover_axes is not None:
        return mover_axes, "command"
    fresh = pilot.fresh(wall)
    if fresh is not None:
        return fresh, "manual"
    return NEUTRAL, "idle"


class Motion:
    """The running move/goto, the pilot's input, and the MANUAL_CONTROL each tick sends.

    ``policy``: "always" (every tick, neutral when idle), "active" (only while something moves,
    then ``ACTIVE_TAIL_S`` of neutral) or "off" (never).
    """

    def __init__(self, policy: str, stale_s: float, deadband: int) -> None:
        self.policy = policy
        self.pilot = PilotInput(stale_s, deadband)
        self.mover: Mover | None = None
        self.ticket: Ticket | None = None
        self.sent: Axes = NEUTRAL
        self.source = "idle"  # idle | manual | move | goto
        self.notes: list[str] = []
        self._active_until = -math.inf

    def start(self, mover: Mover, detail: str) -> Ticket:
        if self.mover is not None:
            self.end(Outcome("rejected", f"replaced by a new {mover.kind}"))
        self.mover, self.ticket = mover, Ticket(detail)
        return self.ticket

    def end(self, outcome: Outcome) -> None:
        if (
            self.mover is not None
            and self.mover.hold
            and self.ticket is not None
            and self.ticket.outcome
        ):
            self.notes.append(f"station keeping ended: {outcome.detail}")
        if self.ticket is not None:
            self.ticket.settle(outcome.verdict, outcome.detail)
        self.mover, self.ticket = None, None

    def tick(self, now: float, state: VehicleState, wall: float | None = None) -> Axes | None:
        """The axes to send now, or None when the policy sends nothing."""
        wall = now if wall is None else wall
        if self.mover is not None:
            self._check(now, state)
        mover_axes = None
        if self.mover is not None:
            if self.pilot.active(wall):
                src = f" ({self.pilot.source})" if self.pilot.source else ""
                self.end(Outcome("rejected", f"preempted by the pilot's manual input{src}"))
            else:
                mover_axes = self.mover.axes(now, state)
        axes, source = choose(wall, self.pilot, mover_axes)
        self.source = self.mover.kind if source == "command" and self.mover is not None else source
        if source != "idle":
            self._active_until = now + ACTIVE_TAIL_S
        if self.policy == "always" or (self.policy == "active" and now <= self._active_until):
            self.sent = axes
            return axes
        return None

    def _check(self, now: float, state: VehicleState) -> None:
        mover = self.mover
        assert mover is not None
        why = "" if state.armed else f"{mover.kind} stopped: the vehicle disarmed"
        if not why and mover.kind == "goto" and state.custom_mode not in ardusub.DEPTH_HOLD_MODES:
            why = f"goto stopped: the mode changed to {state.mode}"
        if why:
            self.notes.append(why)
            self.end(Outcome("rejected", why))
            return
        outcome = mover.poll(now, state)
        if outcome is None:
            return
        if outcome.verdict == "accepted" and mover.hold:  # reached: answer, keep station
            if self.ticket is not None:
                self.ticket.settle(outcome.verdict, outcome.detail + "; holding station")
            return
        self.end(outcome)
