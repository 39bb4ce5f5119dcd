"""The tether-loss policy: is the surface alive, and what the vehicle does when it is not. Pure.

The surface station publishes ``SurfaceHeartbeat``; their age is judged on ``wall`` time (the
tether and the surface live in real time, also in a simulation running faster). The policy's
own timing (``surface_after_s``) is on ``now``, the service clock, like everything the vehicle
does.

- ``waiting``: no surface heard yet. With ``require_surface`` false the policy only arms on the
  first heartbeat (ArduSub's own FS_GCS rule), so a stack without a surface station dives; with
  it true, a start without a surface counts as a loss after ``timeout_s``.
- ``linked``: a heartbeat younger than ``timeout_s``.
- ``lost``: the action is ``hold`` (ALT_HOLD at the present depth, neutral sticks) and, for
  ``hold_then_surface``, ``surface`` (SURFACE mode) after ``surface_after_s``; ``surface``
  surfaces at once, ``hold`` holds until the tether is back.

While lost, ``gcs_alive`` is False: the service stops everything ArduSub counts as a live GCS
(HEARTBEAT and MANUAL_CONTROL from the GCS sysid), so ArduSub's own FS_GCS failsafe fires if
the surface stays away — the backstop when this service itself fails. ``directive`` says
what to ask the autopilot each tick (a mode, a depth to hold); motion commands are refused
with ``refusal``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from services.vehicle import ardusub
from services.vehicle.commands import Outcome
from services.vehicle.core import Refused, VehicleCore
from shared.messages.tether import TetherAction, TetherLink, TetherState

POLICIES = ("hold_then_surface", "hold", "surface")
MODE_RETRY_S = 2.0  # ask for the policy's mode again this long after the last ask
EventKind = Literal["lost", "surface", "restored"]
# vehicle/cmd/<name> refused while the tether is lost (disarm and param stay allowed)
MOTION_COMMANDS = frozenset(
    {
        "arm",
        "set_mode",
        "hold_depth",
        "hold_altitude",
        "hold_heading",
        "release",
        "move",
        "goto",
        "land",
    }
)


@dataclass(frozen=True)
class TetherSettings:
    timeout_s: float = 3.0  # wall time without a surface heartbeat: lost
    policy: str = "hold_then_surface"
    surface_after_s: float = 60.0  # service clock: hold this long, then surface
    require_surface: bool = False

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> TetherSettings:
        """From the vehicle service's checked config (services/vehicle/__init__.py)."""
        return cls(
            config["tether_timeout_s"],
            config["tether_policy"],
            config["surface_after_s"],
            config["require_surface"],
        )

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"tether_policy {self.policy!r} is not one of {', '.join(POLICIES)}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ValueError(f"tether_timeout_s must be > 0, got {self.timeout_s!r}")
        if not (math.isfinite(self.surface_after_s) and self.surface_after_s >= 0):
            raise ValueError(f"surface_after_s must be >= 0, got {self.surface_after_s!r}")


@dataclass(frozen=True)
class TetherEvent:
    """A change the service logs (and acts on: see ``directive``)."""

    kind: EventKind
    text: str


@dataclass(frozen=True)
class Directive:
    """What to ask the autopilot now: a mode (by name) and/or a depth to hold."""

    set_mode: str | None = None
    hold_depth_m: float | None = None


class TetherPolicy:
    def __init__(self, settings: TetherSettings, now: float, wall: float) -> None:
        self.settings = settings
        self._now = now  # the service clock at the last update
        self.link: TetherLink = "waiting"
        self.station = ""
        self.heard = -math.inf  # wall time of the last heartbeat
        self.started = wall
        self.lost_at: float | None = None  # service clock
        self.losses = 0
        self.reason = ""
        self._mode_asked = -math.inf
        self._held = False  # the present depth is held since this loss
        self._surfaced = False  # SURFACE was entered since this loss

    # -- inputs --------------------------------------------------------------------------
    def on_heartbeat(self, station: str, wall: float) -> None:
        if wall >= self.heard:
            self.heard, self.station = wall, station

    def update(self, now: float, wall: float) -> list[TetherEvent]:
        """Judge the tether and advance the policy (call at the supervise rate); returns what
        changed: lost, surface (hold_then_surface's time is up), restored."""
        return self._judge(now, wall) + self._advance(now)

    def _judge(self, now: float, wall: float) -> list[TetherEvent]:
        s = self.settings
        fresh = wall - self.heard < s.timeout_s
        if fresh and self.link != "linked":
            was_lost = self.link == "lost"
            self.link, self.lost_at, self.reason = "linked", None, ""
            if was_lost:
                return [TetherEvent("restored", f"tether back: {self.station} heard again")]
            return []
        if fresh or self.link == "lost":
            return []
        if self.link == "waiting" and not (
            s.require_surface and wall - self.started >= s.timeout_s
        ):
            return []
        if self.link == "waiting":
            self.reason = f"no surface station heard in {s.timeout_s:g} s (require_surface)"
        else:
            self.reason = (
                f"no surface heartbeat from {self.station or 'the surface'} for {s.timeout_s:g} s"
            )
        self.link, self.lost_at, self.losses = "lost", now, self.losses + 1
        self._held = self._surfaced = False
        self._mode_asked = -math.inf
        return [TetherEvent("lost", f"tether lost: {self.reason}; {self.plan()}")]

    # -- the policy ----------------------------------------------------------------------
    @property
    def action(self) -> TetherAction:
        return self._action_at(self._now)

    def _action_at(self, now: float) -> TetherAction:
        if self.lost_at is None:
            return "none"
        policy = self.settings.policy
        if policy == "surface":
            return "surface"
        if policy == "hold_then_surface" and now - self.lost_at >= self.settings.surface_after_s:
            return "surface"
        return "hold"

    def plan(self) -> str:
        p, t = self.settings.policy, self.settings.surface_after_s
        if p == "surface":
            return "surfacing"
        if p == "hold":
            return "holding depth until it is back"
        return f"holding depth, surfacing in {t:g} s"

    def _advance(self, now: float) -> list[TetherEvent]:
        before = self._action_at(self._now)
        self._now = now
        if before == "hold" and self._action_at(now) == "surface":
            self._mode_asked = -math.inf
            return [
                TetherEvent(
                    "surface",
                    f"tether still lost after {self.settings.surface_after_s:g} s: surfacing",
                )
            ]
        return []

    @property
    def gcs_alive(self) -> bool:
        """Whether to send ArduSub what counts as a live GCS (HEARTBEAT, MANUAL_CONTROL)."""
        return self.link != "lost"

    def directive(
        self, now: float, armed: bool, custom_mode: int, depth_m: float | None, max_depth_m: float
    ) -> Directive:
        """What to ask the autopilot now (call each supervise tick; a mode is asked again at
        most every ``MODE_RETRY_S``, in case the first ask was lost)."""
        action = self._action_at(now)
        if action == "none" or not armed:
            return Directive()
        want = "ALT_HOLD" if action == "hold" else "SURFACE"
        in_mode = (
            custom_mode in ardusub.DEPTH_HOLD_MODES
            if action == "hold"
            else custom_mode == ardusub.MODES["SURFACE"]
        )
        if action == "surface" and in_mode:
            self._surfaced = True
        if not in_mode:
            # ArduSub leaves SURFACE for ALT_HOLD itself once at the surface: it is done
            if self._surfaced or now - self._mode_asked < MODE_RETRY_S:
                return Directive()
            self._mode_asked = now
            return Directive(set_mode=want)
        if action == "hold" and not self._held and depth_m is not None:
            self._held = True
            return Directive(hold_depth_m=min(max(depth_m, 0.0), max_depth_m))
        return Directive()

    def refusal(self, what: str) -> str | None:
        """Why ``what`` (a motion command, pilot input) is refused now, or None."""
        if self.link != "lost":
            return None
        doing = {"hold": "holding depth", "surface": "surfacing"}[self._action_at(self._now)]
        return f"{what} refused: the tether is lost ({self.reason}); the vehicle is {doing}"

    def message(self, now: float, wall: float, stamp_ns: int) -> TetherState:
        action = self._action_at(now)
        surface_in = None
        if self.lost_at is not None and self.settings.policy == "hold_then_surface":
            surface_in = max(self.lost_at + self.settings.surface_after_s - now, 0.0)
        return TetherState(
            stamp_ns=stamp_ns,
            link=self.link,
            action=action,
            policy=self.settings.policy,  # type: ignore[arg-type]
            station=self.station,
            heartbeat_age_s=max(wall - self.heard, 0.0) if math.isfinite(self.heard) else None,
            lost_for_s=None if self.lost_at is None else max(now - self.lost_at, 0.0),
            surface_in_s=surface_in,
            gcs_heartbeat=self.gcs_alive,
            losses=self.losses,
            reason=self.reason,
        )


def step(policy: TetherPolicy, core: VehicleCore, now: float, wall: float) -> list[str]:
    """One supervise tick of the policy on the vehicle core (what it wants sent goes to the
    core's outbox); returns the lines to log."""
    notes: list[str] = []
    for event in policy.update(now, wall):
        notes.append(event.text)
        if event.kind == "lost":  # neutral sticks: the last MANUAL_CONTROL until it is back
            core.motion.end(Outcome("rejected", event.text))
            core.motion.pilot.forget(wall)
            core.manual_tick(now, wall)
        elif event.kind == "surface":
            core.holds.release(True, True, event.text)
    st = core.state
    if not st.link.connected:
        return notes
    order = policy.directive(
        now, st.armed, st.custom_mode, st.depth_m(now), core.settings.max_depth_m
    )
    try:
        if order.set_mode is not None:
            core.set_mode(order.set_mode, now)
            notes.append(f"tether lost: asking the autopilot for {order.set_mode}")
        if order.hold_depth_m is not None:
            core.hold_depth(order.hold_depth_m, now)
            notes.append(f"tether lost: holding {order.hold_depth_m:.2f} m")
    except Refused as exc:
        notes.append(f"tether policy: {exc.reason}")
    return notes
