"""Landing on the seabed and lifting off again: contact detection and the landing phases. Pure.

The vehicle service is the one owner of the landing state (issue 17: "land, then pick"):

- **descending**: ALT_HOLD, the streamed depth target running down at ``max_descent_m_s`` and
  never more than ``descent_lead_m`` below the vehicle, so ArduSub's depth controller pushes
  down once the hull stops on the seabed (and no faster than asked before).
- **contact** (``ContactDetector``): altitude at most ``contact_altitude_m``, the vehicle still
  (|depth rate| < ``still_speed_m_s``) while descent is commanded, for ``contact_settle_s`` of
  service time; lost again when the altitude rises above ``release_altitude_m``.
- **landed**: STABILIZE, MANUAL_CONTROL z below neutral pressing the vehicle down with
  ``down_thrust`` of full vertical thrust; x/y/r stay free for small moves. ArduSub passes the
  pilot's throttle straight to the motors in STABILIZE (and MANUAL), while ALT_HOLD would turn
  it into a climb-rate demand and fight the seabed; STABILIZE also keeps roll, pitch and yaw.
- **lifting**: ALT_HOLD again, holding the altitude held before landing (or ``lift_altitude_m``);
  hover once within ``lift_tolerance_m`` for the settle time (or at ``lift_timeout_s``).

Altitude below the echosounder's minimum range comes from the seabed the vehicle measured last
(``VehicleState.altitude_m``): the sounder is mounted at the bottom of the frame
(``shared.frames.Mounts.rangefinder_m``), so a landed vehicle reads ~0 m.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from services.vehicle import ardusub
from services.vehicle.commands import Outcome, Refused, Ticket
from services.vehicle.setpoints import DepthHold, Settle

if TYPE_CHECKING:
    from services.vehicle.core import VehicleCore

Phase = Literal["hover", "descending", "landed", "lifting"]
HOVER, DESCENDING, LANDED, LIFTING = "hover", "descending", "landed", "lifting"


@dataclass(frozen=True)
class LandingSettings:
    contact_altitude_m: float = 0.12  # from the echosounder, which sits at the frame's bottom
    release_altitude_m: float = 0.2
    still_speed_m_s: float = 0.05
    contact_settle_s: float = 0.5
    pushing_margin_m: float = 0.05  # depth target this far below the vehicle: pushing down
    descent_lead_m: float = 0.3
    land_timeout_s: float = 90.0
    lift_altitude_m: float = 0.5
    lift_tolerance_m: float = 0.1
    lift_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        if not self.release_altitude_m > self.contact_altitude_m:
            raise ValueError(
                f"release_altitude_m ({self.release_altitude_m:g} m) must be above "
                f"contact_altitude_m ({self.contact_altitude_m:g} m)"
            )


class ContactDetector:
    """Seabed contact from altitude, vertical speed and the commanded thrust, debounced."""

    def __init__(self, settings: LandingSettings) -> None:
        self.s = settings
        self.contact = False
        self._since: float | None = None

    def update(
        self, now: float, altitude_m: float | None, v_down_m_s: float | None, pushing_down: bool
    ) -> bool:
        """Take one sample; returns whether ``contact`` changed."""
        s = self.s
        if self.contact:
            if altitude_m is not None and altitude_m > s.release_altitude_m:
                self.contact, self._since = False, None
                return True
            return False
        seen = (
            pushing_down
            and altitude_m is not None
            and altitude_m <= s.contact_altitude_m
            and v_down_m_s is not None
            and abs(v_down_m_s) < s.still_speed_m_s
        )
        if not seen:
            self._since = None
            return False
        if self._since is None:
            self._since = now
        if now - self._since >= s.contact_settle_s:
            self.contact = True
            return True
        return False

    def reset(self) -> None:
        self.contact, self._since = False, None


class VerticalSpeed:
    """Vertical speed (positive descending) from the depth's change over ``window_s``.

    Not GLOBAL_POSITION_INT.vz: with a DVL that is the DVL's velocity, and a DVL loses bottom
    lock at the seabed (the A50's minimum altitude is 5 cm; the twin then repeats its last
    velocity), while the depth sensor goes on measuring."""

    def __init__(self, window_s: float = 0.5) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()

    def update(self, now: float, depth_m: float | None) -> float | None:
        if depth_m is None:
            self._samples.clear()
            return None
        samples = self._samples
        samples.append((now, depth_m))
        while len(samples) > 2 and now - samples[1][0] >= self.window_s:
            samples.popleft()
        t0, d0 = samples[0]
        if now - t0 < self.window_s / 2:
            return None
        return (depth_m - d0) / (now - t0)


def descent_target(
    target_m: float, depth_m: float, rate_m_s: float, dt: float, lead_m: float, max_depth_m: float
) -> float:
    """The next depth target of a descent: ``rate_m_s`` deeper per second, at most ``lead_m``
    below the vehicle (ArduSub pushes down by the error, not by a runaway target)."""
    return min(target_m + rate_m_s * max(dt, 0.0), depth_m + lead_m, max_depth_m)


def hold_down_z(down_thrust: float, gain: float, throttle_gain: float) -> int:
    """MANUAL_CONTROL z for ``down_thrust`` (0..1) of full vertical thrust, downward.

    ArduSub (joystick.cpp) maps z to the throttle channel as 1500 + (z - 500) * 0.8 * gain *
    JS_THR_GAIN us and STABILIZE passes the channel's -1..1 (1100..1900 us) to the motors, so
    the thrust fraction is (500 - z) / 500 * gain * JS_THR_GAIN. Limited to 0..500: at most
    gain * JS_THR_GAIN of full thrust can be asked for."""
    scale = max(gain * throttle_gain, 1e-6)
    return int(round(min(max(500.0 - 500.0 * down_thrust / scale, 0.0), 500.0)))


def joystick_gain(params: dict[str, float]) -> tuple[float, float]:
    """ArduSub's pilot gain at boot (init_joystick) and JS_THR_GAIN, from its parameters
    (defaults 0.5 and 1.0 when not read)."""
    default = params.get("JS_GAIN_DEFAULT", 0.5)
    low, high = params.get("JS_GAIN_MIN", 0.25), params.get("JS_GAIN_MAX", 1.0)
    steps = params.get("JS_GAIN_STEPS", 4.0)
    if steps <= 1 or low - 0.01 < default < high + 0.01:
        gain = min(max(default, low), high)
    else:
        gain = low + (steps // 2 - 1) * (high - low) / (steps - 1)
    return min(max(gain, 0.1), 1.0), params.get("JS_THR_GAIN", 1.0)


@dataclass
class Landing:
    """What the lander is doing: the phase, the request's numbers and its deadline."""

    phase: Phase = HOVER
    down_thrust: float = 0.3
    max_descent_m_s: float = 0.25
    last_t: float | None = None
    deadline: float | None = None  # set at the phase's first step
    hover_altitude_m: float | None = None  # the altitude held before landing: lift back to it
    lift_altitude_m: float = 0.5
    in_stabilize: bool = False  # the hold-down mode is confirmed
    switching: str = ""  # a mode asked for and not yet confirmed


class Lander:
    """The landing phases on a ``VehicleCore``: ``request`` (the land/lift command), ``step``
    (each supervise tick), ``z_override`` (the hold-down throttle for MANUAL_CONTROL)."""

    def __init__(self, core: VehicleCore, settings: LandingSettings, settle_s: float = 1.0) -> None:
        self.core, self.s = core, settings
        self.detector = ContactDetector(settings)
        self.job = Landing()
        self.landings = 0  # touchdowns confirmed (STABILIZE pressing)
        self.notes: list[str] = []
        self._hold: DepthHold | None = None  # the depth target the lander streams
        self._settle = Settle(settings.lift_tolerance_m, settle_s)
        self.speed = VerticalSpeed(settings.contact_settle_s)
        self._now = 0.0

    @property
    def phase(self) -> Phase:
        return self.job.phase

    @property
    def bottom_contact(self) -> bool:
        return self.detector.contact

    @property
    def pressing(self) -> bool:
        """The hold-down throttle is in force (STABILIZE, on or back towards the seabed)."""
        j = self.job
        return j.in_stabilize and j.phase in (LANDED, DESCENDING)

    def z_override(self) -> int | None:
        if not self.pressing:
            return None
        return hold_down_z(self.job.down_thrust, *joystick_gain(self.core.param_list.values))

    # -- the command ---------------------------------------------------------------------
    def request(
        self, action: str, down_thrust: float, max_descent_m_s: float, now: float
    ) -> Ticket:
        self._now = now
        if action == "land":
            return self._land(down_thrust, max_descent_m_s, now)
        if action == "lift":
            return self._lift(now)
        raise Refused(f"land: action must be 'land' or 'lift', got {action!r}")

    def _land(self, down_thrust: float, rate: float, now: float) -> Ticket:
        if not (math.isfinite(down_thrust) and 0.0 <= down_thrust <= 1.0):
            raise Refused(f"land: down_thrust must be a fraction in 0..1, got {down_thrust!r}")
        if not (math.isfinite(rate) and 0.0 < rate <= 2.0):
            raise Refused(f"land: max_descent_m_s must be in 0..2 m/s, got {rate!r}")
        core = self.core
        core.motion_preconditions("land", now)
        j, st = self.job, core.state
        if j.phase in (LANDED, DESCENDING):
            j.down_thrust, j.max_descent_m_s = down_thrust, rate
            return Ticket.done("land", f"already {j.phase}; pressing down with {down_thrust:g}")
        alt, depth = st.altitude_m(now), st.depth_m(now)
        if alt is None:
            raise Refused(
                "land needs the seabed in sight: no valid downward rangefinder reading "
                "(DISTANCE_SENSOR) and no recent seabed depth to count from"
            )
        if depth is None:
            raise Refused("land needs the depth (GLOBAL_POSITION_INT or the Bar30): none now")
        held = core.holds.depth
        hover = held.altitude_m if held is not None and held.altitude_m is not None else alt
        ticket = Ticket("land")

        def begin() -> None:
            d = st.depth_m(self._now)
            start = depth if d is None else d
            self.job = Landing(DESCENDING, down_thrust, rate, hover_altitude_m=hover)
            self._start_hold(DepthHold(start, core.settings.max_depth_m))
            self.detector.reset()
            ticket.settle(
                "accepted",
                f"descending from {start:.2f} m ({alt:.2f} m above the seabed) at up to "
                f"{rate:g} m/s",
            )

        self._in_mode("ALT_HOLD", begin, lambda detail: ticket.settle("rejected", detail))
        return ticket

    def _lift(self, now: float) -> Ticket:
        self.core.require_link(now)
        self.core.require_armed("lift")
        j = self.job
        if j.phase == HOVER:
            return Ticket.done("lift", "not landed: hovering already")
        if j.phase == LIFTING:
            return Ticket.done("lift", f"already lifting to {j.lift_altitude_m:.2f} m")
        ticket = Ticket("lift")
        self._start_lift(j.hover_altitude_m or self.s.lift_altitude_m, ticket)
        return ticket

    def _start_lift(self, altitude_m: float, ticket: Ticket | None) -> None:
        core, j = self.core, self.job
        before = j.phase
        j.phase, j.lift_altitude_m, j.deadline = LIFTING, altitude_m, None
        self._settle.since = None

        def begin() -> None:
            j.in_stabilize = False
            st, s = core.state, core.settings
            seabed, depth = st.seabed_depth_m(self._now), st.depth_m(self._now)
            if seabed is not None:
                hold = DepthHold.at_altitude(altitude_m, seabed, s.max_depth_m, s.seabed_tau_s)
            else:  # nothing to count from: climb by the altitude from here
                hold = DepthHold(max((depth or 0.0) - altitude_m, 0.0), s.max_depth_m)
            self._start_hold(hold)
            if ticket is not None:
                ticket.settle("accepted", f"lifting to {altitude_m:.2f} m above the seabed")

        def refused(detail: str) -> None:
            j.phase = before
            if ticket is not None:
                ticket.settle("rejected", detail)

        self._in_mode("ALT_HOLD", begin, refused)

    def _in_mode(self, mode: str, then: Callable[[], None], refused: Callable[[str], None]) -> None:
        """Run ``then`` in ``mode``: at once, or once the autopilot confirms the switch."""
        core = self.core
        if core.state.custom_mode == ardusub.mode_number(mode):
            then()
            return
        self.job.switching = mode
        job = self.job

        def done(outcome: Outcome) -> None:
            job.switching = ""
            if outcome.verdict == "accepted":
                then()
                return
            detail = f"switching to {mode} first: {outcome.detail}"
            self.notes.append(f"landing: {detail}")
            refused(detail)

        core.set_mode(mode, self._now).when_done(done)

    def _start_hold(self, hold: DepthHold) -> None:
        self._hold = hold
        self.core.holds.start_depth(hold)

    # -- each tick -----------------------------------------------------------------------
    def step(self, now: float) -> None:
        self._now = now
        j, st = self.job, self.core.state
        alt, depth = st.altitude_m(now), st.depth_m(now)
        ours = self._hold is not None and self.core.holds.depth is self._hold
        pushing = self.pressing and j.down_thrust > 0
        if j.phase == DESCENDING and not j.in_stabilize and ours and depth is not None:
            assert self._hold is not None
            pushing = self._hold.depth_m - depth >= self.s.pushing_margin_m
        if self.detector.update(now, alt, self.speed.update(now, depth), pushing):
            shown = "no altitude" if alt is None else f"altitude {alt:.2f} m"
            self.notes.append(
                f"seabed contact {'seen' if self.detector.contact else 'lost'} ({shown})"
            )
        if self.detector.contact:
            st.resting_on_seabed(now)
        if j.phase == HOVER:
            return
        if j.deadline is None:
            timeout = self.s.lift_timeout_s if j.phase == LIFTING else self.s.land_timeout_s
            j.deadline, j.last_t = now + timeout, now
        why = self._broken(ours)
        if why:
            self._end(f"landing ended: {why}")
        elif j.phase == DESCENDING and not j.in_stabilize:
            self._descend(now, depth)
        elif j.phase == DESCENDING:  # contact lost while pressing: back down, in STABILIZE
            if self.detector.contact:
                j.phase = LANDED
                self.notes.append("landed again")
            elif now >= j.deadline:
                self.notes.append(
                    f"landing: no seabed contact again within {self.s.land_timeout_s:g} s: lifting"
                )
                self._start_lift(j.hover_altitude_m or self.s.lift_altitude_m, None)
        elif j.phase == LANDED and not self.detector.contact:
            j.phase, j.deadline = DESCENDING, now + self.s.land_timeout_s
        elif j.phase == LIFTING and not j.switching:
            self._lifting(now, alt)

    def _broken(self, ours: bool) -> str:
        """Why the landing can no longer go on ("" when it can)."""
        j, st = self.job, self.core.state
        if not st.armed:
            return "the vehicle disarmed"
        if j.switching:
            return ""
        want = "STABILIZE" if j.in_stabilize else "ALT_HOLD"
        if st.custom_mode != ardusub.mode_number(want):
            return f"the mode changed to {st.mode}"
        if not j.in_stabilize and not ours:
            return "the depth target was replaced or released"
        return ""

    def _descend(self, now: float, depth: float | None) -> None:
        j, s, hold = self.job, self.s, self._hold
        assert hold is not None and j.deadline is not None and j.last_t is not None
        if depth is not None:
            hold.depth_m = descent_target(
                hold.depth_m,
                depth,
                j.max_descent_m_s,
                now - j.last_t,
                s.descent_lead_m,
                self.core.settings.max_depth_m,
            )
        j.last_t = now
        if j.switching:
            return
        if self.detector.contact:
            self._in_mode("STABILIZE", self._touched_down, self._cannot_press)
        elif now >= j.deadline:
            here = depth if depth is not None else hold.depth_m
            self._end(
                f"landing: no seabed contact seen within {s.land_timeout_s:g} s; holding "
                f"{here:.2f} m",
                hold_m=here,
            )

    def _touched_down(self) -> None:
        """STABILIZE confirmed: stop the depth target and press down."""
        j = self.job
        if self._hold is not None and self.core.holds.depth is self._hold:
            self.core.holds.release(True, False)
        self._hold = None
        j.in_stabilize = True
        j.phase = LANDED if self.detector.contact else DESCENDING
        j.deadline = self._now + self.s.land_timeout_s
        self.landings += 1
        self.notes.append(f"landed: pressing down with {j.down_thrust:g} of full thrust")

    def _cannot_press(self, detail: str) -> None:
        depth = self.core.state.depth_m(self._now)
        self._end(f"landing: cannot hold the vehicle down ({detail})", hold_m=depth)

    def _lifting(self, now: float, alt: float | None) -> None:
        j = self.job
        assert j.deadline is not None
        error = None if alt is None else alt - j.lift_altitude_m
        if self._settle.update(error, now):
            j.phase = HOVER
            self.notes.append(f"lifted off: hovering {j.lift_altitude_m:.2f} m above the seabed")
        elif now >= j.deadline:
            j.phase = HOVER
            self.notes.append(
                f"lift: not within ±{self.s.lift_tolerance_m:g} m of {j.lift_altitude_m:.2f} m "
                f"in {self.s.lift_timeout_s:g} s; the hold stays"
            )

    def _end(self, why: str, hold_m: float | None = None) -> None:
        """Back to hover: ``hold_m`` replaces the descent's target with a depth held here."""
        self.notes.append(why)
        self.job = Landing(hover_altitude_m=self.job.hover_altitude_m)
        if hold_m is not None and self.core.holds.depth is self._hold:
            self._start_hold(DepthHold(hold_m, self.core.settings.max_depth_m))
        self._hold = None
