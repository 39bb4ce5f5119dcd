"""The vehicle service's logic without I/O: what to send the autopilot, when, and why not.

``VehicleCore`` takes received MAVLink messages and the service clock's ``now``; what it wants
sent accumulates in ``outbox`` (the service writes it to the link after each call). Commands
return a ``Ticket`` that settles — accepted, rejected with the reason, timed out — when the
autopilot confirms; ``Refused`` is raised, with nothing sent, when a request cannot be acted on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub, mapping
from services.vehicle.commands import CommandTracker, Outcome, ParamTracker, Refused, Ticket
from services.vehicle.goto import DEFAULT_GAINS, GotoGains
from services.vehicle.holds import Holds
from services.vehicle.landing import Lander, LandingSettings
from services.vehicle.lease import PilotLease
from services.vehicle.motion import Axes, GotoMove, Motion, TimedMove
from services.vehicle.origin import EkfOrigin
from services.vehicle.paramlist import ParamList
from services.vehicle.setpoints import DepthHold
from services.vehicle.state import LinkMonitor, VehicleState, wrap_2pi
from services.vehicle.streams import StreamRequests
from shared.frames import quaternion_from_matrix, rot_zyx
from shared.messages import FrameTransform, FrameTransforms, Time
from shared.messages.foxglove import Quaternion, Vector3
from shared.messages.teleop import LeaseState
from shared.messages.vehicle import VehicleTelemetry

PilotVerdict = Literal["dropped", "changed", "same"]


@dataclass(frozen=True)
class CoreSettings:
    target_system: int = 1
    target_component: int = 1
    gcs_sysid: int = 255
    link_timeout_s: float = 3.0
    command_timeout_s: float = 3.0
    command_retry_s: float = 1.0
    manual_control: str = "always"  # always | active | off
    manual_timeout_s: float = 0.45  # pilot input age, wall time: neutral strictly within 0.5 s
    manual_deadband: int = 50
    lease_timeout_s: float = 2.0  # a kept teleop/lease state not republished this long lapses
    depth_rate_hz: float = 4.0
    heading_rate_hz: float = 2.0
    settle_s: float = 1.0
    max_depth_m: float = 50.0
    seabed_tau_s: float = 2.0
    goto_max_distance_m: float = 200.0
    goto_gains: GotoGains = DEFAULT_GAINS
    local_position_timeout_s: float = 1.0
    surface_pressure_pa: float = 101325.0
    water_density_kg_m3: float = 1025.0
    streams: tuple[tuple[int, float], ...] = ()  # (msgid, rate Hz) asked on (re)connect
    heartbeat_hz: float = 1.0  # GCS HEARTBEAT, by the service clock and by vehicle time
    read_params: bool = True  # PARAM_REQUEST_LIST on (re)connect
    ekf_origin: EkfOrigin | None = None  # set one when the vehicle has none (None: never)
    seabed_memory_s: float = 120.0  # below the sounder's minimum range: the seabed measured
    seabed_memory_m: float = 3.0  # this recently and this near counts
    landing: LandingSettings = LandingSettings()


class VehicleCore:
    def __init__(self, settings: CoreSettings) -> None:
        s = self.settings = settings
        self.state = VehicleState(
            s.surface_pressure_pa,
            s.water_density_kg_m3,
            s.local_position_timeout_s,
            s.gcs_sysid,
            LinkMonitor(s.link_timeout_s),
            seabed_memory_s=s.seabed_memory_s,
            seabed_memory_m=s.seabed_memory_m,
        )
        self.commands = CommandTracker(s.command_retry_s)
        self.params = ParamTracker(s.command_retry_s)
        self.holds = Holds(s.depth_rate_hz, s.heading_rate_hz, s.settle_s)
        self.motion = Motion(s.manual_control, s.manual_timeout_s, s.manual_deadband)
        self.lease = PilotLease(s.lease_timeout_s)
        self.lander = Lander(self, s.landing, s.settle_s)
        self.pilot_dropped = 0  # vehicle/manual samples from a station without the lease
        self.outbox: list[Any] = []
        self.notes: list[str] = []  # things the service should log (warnings)
        self.streams = StreamRequests(s.streams)
        self.param_list = ParamList()
        self.origin = s.ekf_origin if s.ekf_origin is not None else EkfOrigin(enabled=False)
        self._hb_at: tuple[float, float | None] | None = None  # last GCS HEARTBEAT: now, boot s

    # -- receiving -----------------------------------------------------------------------
    def receive(self, msg: Any, now: float) -> mapping.Text | None:
        """Take one MAVLink message; returns a STATUSTEXT to publish."""
        s = self.settings
        event = mapping.decode(self.state, msg, now, s.target_system, s.target_component)
        if isinstance(event, mapping.Heartbeat):
            if self.state.link.update(now) == "connected":
                self._on_connect(now)
            self.commands.on_state(self.state)
            self.notes += self.holds.check(self.state)
        elif isinstance(event, mapping.Ack):
            if (
                event.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
                and event.command not in self.commands.pending
            ):
                note = self.streams.on_ack(event.result)
                if note is not None:
                    self.notes.append(note)
                self._send_link_upkeep(now)  # the next stream request, at once
            else:
                self.commands.on_ack(event.command, event.result, now, self.state)
        elif isinstance(event, mapping.ParamValue):
            self.params.on_value(event.name, event.value)
            self.param_list.on_value(event.name, event.value, event.index, event.count, now)
        elif isinstance(event, mapping.Origin):
            if not self.origin.known:
                self.notes.append(
                    f"the autopilot's EKF origin: {event.lat_deg:.6f}, {event.lon_deg:.6f}, "
                    f"{event.alt_m:.1f} m"
                )
            self.origin.on_origin(event.lat_deg, event.lon_deg, event.alt_m)
        elif isinstance(event, mapping.Rebooted):
            self.state.origin_alt_m = None  # asked again below; depth is relative_alt until then
            self.notes.append(
                "the autopilot restarted (its uptime went back): asking for its streams, "
                "parameters and origin again"
            )
            self._on_connect(now)
        elif isinstance(event, mapping.Text):
            self.commands.on_text(event.text, now)
            return event
        return None

    # -- periodic work -------------------------------------------------------------------
    def heartbeat_due(self, now: float) -> bool:
        """A GCS HEARTBEAT is due: ``1/heartbeat_hz`` passed on the service clock or in vehicle
        time (the autopilot's uptime), whichever is first. A lockstep SITL running faster than
        the service's clock (or a twin ahead of it) still hears one per second of its time."""
        if self._hb_at is None:
            return True
        period = 1.0 / self.settings.heartbeat_hz
        at, boot_at = self._hb_at
        boot = self.state.link.boot_time_s
        if now - at >= period * 0.999:
            return True
        return boot is not None and boot_at is not None and not 0 <= boot - boot_at < period

    def heartbeat(self, now: float = 0.0) -> None:
        self._hb_at = (now, self.state.link.boot_time_s)
        self.outbox.append(mapping.gcs_heartbeat())

    def supervise(self, now: float) -> None:
        """Link state, command resends and timeouts, holds and their waiters (call at ~20 Hz)."""
        s = self.settings
        change = self.state.link.update(now)
        if change == "lost":
            reason = self.state.link.reason(now)
            self.notes.append(reason)
            self.commands.fail_all(reason)
            self.params.fail_all(reason)
            self.motion.end(Outcome("rejected", reason))
            self.holds.end_waiters(None, reason)
        elif change == "connected":
            self._on_connect(now)
        if self.state.link.connected:
            self._send_link_upkeep(now)
        self._send_due(now)
        self.commands.expire(now)
        self.params.expire(now)
        self.notes += self.holds.check(self.state)
        self.lander.step(now)
        self.notes += self.lander.notes
        self.lander.notes.clear()
        self.outbox += self.holds.stream(now, self.state, s.target_system, s.target_component)
        self.holds.check_waiters(now, self.state)

    def manual_tick(self, now: float, wall: float | None = None) -> None:
        """The MANUAL_CONTROL to send now (call at the manual rate, 25 Hz, and at once when
        ``on_pilot``/``on_lease`` say the pilot's input changed); ``wall``: pilot input age."""
        axes = self.motion.tick(now, self.state, wall)
        press = self.lander.z_override()
        pilot_drives = self.motion.pilot.active(now if wall is None else wall)
        if press is not None and not pilot_drives:  # landed: held down, x/y free
            base = axes or Axes()
            axes = self.motion.sent = Axes(base.x, base.y, press, base.r)
        if axes is not None:
            self.outbox.append(
                mapping.manual_control(self.settings.target_system, *axes.as_tuple())
            )
        self.notes += self.motion.notes
        self.motion.notes.clear()

    def on_pilot(
        self, axes: Axes, now: float, source: str = "", wall: float | None = None
    ) -> PilotVerdict:
        """Pilot input from station ``source``, received at ``wall`` (default ``now``).

        "dropped" (nothing changes) when a control lease is known and ``source`` does not hold
        it; else "changed" when the input in force changed (send MANUAL_CONTROL at once) or
        "same". Yawing or climbing past the deadband takes that axis from its hold (ArduSub
        would ignore the yaw under an attitude target, and the streamed depth would fight the
        climb)."""
        if not self.lease.allows(source):
            self.pilot_dropped += 1
            return "dropped"
        changed = self.motion.pilot.update(axes, now if wall is None else wall, source)
        band = self.settings.manual_deadband
        for kind, moving in (("heading", abs(axes.r) > band), ("depth", abs(axes.z - 500) > band)):
            if (
                moving
                and (self.holds.heading if kind == "heading" else self.holds.depth) is not None
            ):
                why = f"{kind} hold released: the pilot is {'yawing' if kind == 'heading' else 'climbing'}"
                self.holds.release(kind == "depth", kind == "heading", why)
                self.notes.append(why)
        return "changed" if changed else "same"

    def on_lease(self, msg: LeaseState, wall: float) -> bool:
        """A ``teleop/lease`` state (``wall``: when it came). When the holder changes, input
        from anyone else is forgotten at once (the old holder's last deflection must not drive
        on for the input timeout); returns True when that changed the input in force."""
        note = self.lease.on_state(msg, wall)
        if note is None:
            return False
        self.notes.append(note)
        pilot = self.motion.pilot
        if not self.lease.allows(pilot.source):
            return pilot.forget(wall)
        return False

    # -- preconditions -------------------------------------------------------------------
    def require_link(self, now: float) -> None:
        self.state.link.update(now)
        if not self.state.link.connected:
            raise Refused(self.state.link.reason(now))

    def require_armed(self, what: str) -> None:
        if not self.state.armed:
            raise Refused(f"{what} needs the vehicle armed (it is disarmed): arm first")

    def require_mode(self, what: str, modes: frozenset[int]) -> None:
        if self.state.custom_mode not in modes:
            names = " or ".join(ardusub.mode_name(m) for m in sorted(modes))
            raise Refused(
                f"{what} needs {names} mode (the mode is {self.state.mode or 'unknown'}): "
                f"set_mode {ardusub.mode_name(min(modes))} first, or ask with switch_mode"
            )

    def check_depth(self, depth_m: float) -> None:
        if not math.isfinite(depth_m) or not 0.0 <= depth_m <= self.settings.max_depth_m:
            raise Refused(
                f"depth_m must be a number in 0..{self.settings.max_depth_m:g} m, got {depth_m!r}"
            )

    # -- commands ------------------------------------------------------------------------
    def arm(self, arm: bool, force: bool, now: float) -> Ticket:
        self.require_link(now)
        name = "arm" if arm else "disarm"
        if self.state.armed == arm:
            return Ticket.done(name, f"already {'armed' if arm else 'disarmed'}")
        params = (1.0 if arm else 0.0, ardusub.FORCE_ARM_MAGIC if force else 0.0)

        def accepted() -> None:
            self.state.armed = arm

        return self._command(
            name,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            params,
            now,
            confirm=lambda st: st.armed == arm,
            on_accept=accepted,
        )

    def set_mode(self, mode: str, now: float) -> Ticket:
        try:
            number = ardusub.mode_number(mode)
        except ValueError as exc:
            raise Refused(str(exc)) from None
        self.require_link(now)
        name = f"set_mode {ardusub.mode_name(number)}"
        if self.state.custom_mode == number:
            return Ticket.done(name, f"already in {ardusub.mode_name(number)}")

        def accepted() -> None:
            self.state.custom_mode = number

        params = (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(number))
        return self._command(
            name,
            mavlink.MAV_CMD_DO_SET_MODE,
            params,
            now,
            confirm=lambda st: st.custom_mode == number,
            on_accept=accepted,
        )

    def hold_depth(
        self,
        depth_m: float,
        now: float,
        wait: bool = False,
        tolerance_m: float = 0.1,
        timeout_s: float = 30.0,
    ) -> Ticket:
        self.check_depth(depth_m)
        self._hold_preconditions("hold_depth", ardusub.DEPTH_HOLD_MODES, now)
        self.holds.start_depth(DepthHold(depth_m, self.settings.max_depth_m))
        return self._hold("depth", f"holding {depth_m:.2f} m", wait, tolerance_m, timeout_s, now)

    def hold_altitude(
        self,
        altitude_m: float,
        now: float,
        wait: bool = False,
        tolerance_m: float = 0.1,
        timeout_s: float = 30.0,
    ) -> Ticket:
        if not math.isfinite(altitude_m) or not 0.0 < altitude_m <= self.settings.max_depth_m:
            raise Refused(
                f"altitude_m must be a number in 0..{self.settings.max_depth_m:g} m, got {altitude_m!r}"
            )
        self._hold_preconditions("hold_altitude", ardusub.DEPTH_HOLD_MODES, now)
        seabed = self.state.seabed_depth_m(now)
        if seabed is None:
            raise Refused(
                "hold_altitude needs a valid downward rangefinder reading (DISTANCE_SENSOR) "
                "and a depth: none now (out of range?)"
            )
        s = self.settings
        self.holds.start_depth(
            DepthHold.at_altitude(altitude_m, seabed, s.max_depth_m, s.seabed_tau_s)
        )
        return self._hold(
            "depth",
            f"holding {altitude_m:.2f} m above the seabed",
            wait,
            tolerance_m,
            timeout_s,
            now,
        )

    def hold_heading(
        self,
        heading_rad: float,
        now: float,
        wait: bool = False,
        tolerance_rad: float = 0.05,
        timeout_s: float = 30.0,
    ) -> Ticket:
        if not math.isfinite(heading_rad):
            raise Refused(f"heading_rad must be a finite number, got {heading_rad!r}")
        self._hold_preconditions("hold_heading", ardusub.ATTITUDE_TARGET_MODES, now)
        self.holds.start_heading(heading_rad)
        detail = f"holding heading {math.degrees(wrap_2pi(heading_rad)):.1f} deg"
        return self._hold("heading", detail, wait, tolerance_rad, timeout_s, now)

    def release(self, depth: bool, heading: bool, motion: bool) -> str:
        done = self.holds.release(depth, heading)
        if motion and self.motion.mover is not None:
            done.append(self.motion.mover.kind)
            self.motion.end(Outcome("rejected", f"{self.motion.mover.kind} released"))
        return "released " + ", ".join(done) if done else "nothing to release"

    def move(self, axes: Axes, duration_s: float, now: float) -> Ticket:
        if not math.isfinite(duration_s) or duration_s <= 0:
            raise Refused(f"duration_s must be a positive number, got {duration_s!r}")
        self.motion_preconditions("move", now)
        if axes.r and self.holds.heading is not None:
            raise Refused(
                "move with r (yaw) while hold_heading is active: ArduSub ignores yaw input "
                "under an attitude target; release the heading first"
            )
        return self.motion.start(
            TimedMove(axes, now, duration_s), f"move {axes.as_tuple()} for {duration_s:g} s"
        )

    def goto(
        self,
        north_m: float,
        east_m: float,
        tolerance_m: float,
        timeout_s: float,
        hold: bool,
        now: float,
    ) -> Ticket:
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            raise Refused(f"goto needs finite north_m/east_m, got {north_m!r}, {east_m!r}")
        self.motion_preconditions("goto", now)
        self.require_mode("goto", ardusub.DEPTH_HOLD_MODES)
        st = self.state
        if not st.local_position_valid(now):
            age = st.local_position_age(now)
            shown = "never received" if age is None else f"none for {age:.1f} s"
            raise Refused(f"goto needs the local position (LOCAL_POSITION_NED from a DVL): {shown}")
        if st.yaw_rad(now) is None:
            raise Refused("goto needs the heading (ATTITUDE): none for over a second")
        pos = st.position_ned_m
        assert pos is not None
        dist = math.hypot(north_m - pos[0], east_m - pos[1])
        if dist > self.settings.goto_max_distance_m:
            raise Refused(
                f"goto target is {dist:.1f} m away, beyond goto_max_distance_m "
                f"({self.settings.goto_max_distance_m:g} m)"
            )
        mover = GotoMove(
            north_m, east_m, tolerance_m, now, timeout_s, hold, self.settings.goto_gains
        )
        return self.motion.start(mover, f"goto ({north_m:.2f}, {east_m:.2f})")

    def land(self, action: str, down_thrust: float, max_descent_m_s: float, now: float) -> Ticket:
        """``vehicle/cmd/land`` (services/vehicle/landing.py): answered once the descent or the
        climb has started; ``lander.phase`` follows it."""
        ticket = self.lander.request(action, down_thrust, max_descent_m_s, now)
        self.notes += self.lander.notes
        self.lander.notes.clear()
        return ticket

    def param(self, name: str, value: float | None, now: float) -> Ticket:
        name = name.strip().upper()
        if not name or len(name) > 16 or not all(c.isalnum() or c == "_" for c in name):
            raise Refused(f"bad parameter name {name!r}: up to 16 letters, digits or _")
        if value is not None and not math.isfinite(value):
            raise Refused(f"parameter value must be finite, got {value!r}")
        self.require_link(now)
        try:
            ticket = self.params.submit(name, value, now, self.settings.command_timeout_s)
        except ValueError as exc:
            raise Refused(str(exc)) from None
        self._send_due(now)
        return ticket

    # -- output --------------------------------------------------------------------------
    def telemetry(self, now: float, stamp_ns: int) -> VehicleTelemetry:
        depth, heading = self.holds.depth, self.holds.heading
        mover = self.motion.mover
        return self.state.telemetry(
            now,
            stamp_ns,
            depth_target_m=depth.depth_m if depth else None,
            altitude_target_m=depth.altitude_m if depth else None,
            heading_target_rad=heading.heading_rad if heading else None,
            motion=self.motion.source
            if self.motion.source in ("manual", "move", "goto")
            else "idle",
            goto_target_ned_m=mover.target if isinstance(mover, GotoMove) else None,
            manual_sent=self.motion.sent.as_tuple(),
            landing=self.lander.phase,
            bottom_contact=self.lander.bottom_contact,
        )

    def take_outbox(self) -> list[Any]:
        out, self.outbox = self.outbox, []
        return out

    def take_notes(self) -> list[str]:
        out, self.notes = self.notes, []
        return out

    # -- internals -----------------------------------------------------------------------
    def _command(
        self, name: str, command: int, params: tuple[float, ...], now: float, **kw: Any
    ) -> Ticket:
        try:
            ticket = self.commands.submit(
                name, command, params, now, self.settings.command_timeout_s, **kw
            )
        except ValueError as exc:
            raise Refused(str(exc)) from None
        self._send_due(now)  # on the wire now, not at the next tick
        return ticket

    def _send_due(self, now: float) -> None:
        s = self.settings
        for cmd, confirmation in self.commands.due(now):
            self.outbox.append(
                mapping.command_long(
                    s.target_system, s.target_component, cmd.command, cmd.params, confirmation
                )
            )
        for p in self.params.due(now):
            if p.value is None:
                self.outbox.append(
                    mapping.param_request_read(s.target_system, s.target_component, p.param)
                )
            else:
                self.outbox.append(
                    mapping.param_set(s.target_system, s.target_component, p.param, p.value)
                )

    @property
    def stream_refusals(self) -> int:
        return self.streams.refusals

    def _on_connect(self, now: float) -> None:
        """A (re)connect or a rebooted autopilot: streams, parameters and origin afresh."""
        self.streams.restart()
        if self.settings.read_params:
            self.param_list.start(now)
        self.origin.restart(now)
        self._send_link_upkeep(now)

    def _send_link_upkeep(self, now: float) -> None:
        """What a GCS keeps up on a live link: stream requests (one in flight, resent until
        acknowledged), the parameter list, the EKF origin."""
        s = self.settings
        ts, tc = s.target_system, s.target_component
        asks, notes = self.streams.due(now)
        self.notes += notes
        for msgid, rate in asks:
            self.outbox.append(mapping.message_interval(ts, tc, msgid, rate))
        whole, indices = self.param_list.due(now)
        if whole:
            self.outbox.append(mapping.param_request_list(ts, tc))
        self.outbox += [mapping.param_request_index(ts, tc, i) for i in indices]
        o = self.origin
        for step in o.due(now):
            if step == "set":
                if o.sets == 1:
                    self.notes.append(
                        f"the autopilot has no EKF origin: setting it to {o.lat_deg:.6f}, "
                        f"{o.lon_deg:.6f}, {o.alt_m:.1f} m (SET_GPS_GLOBAL_ORIGIN)"
                    )
                self.outbox.append(mapping.set_gps_global_origin(ts, o.lat_deg, o.lon_deg, o.alt_m))
            else:
                self.outbox.append(
                    mapping.request_message(ts, tc, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
                )

    def _hold_preconditions(self, what: str, modes: frozenset[int], now: float) -> None:
        self.require_link(now)
        self.require_armed(what)
        self.require_mode(what, modes)

    def motion_preconditions(self, what: str, now: float) -> None:
        if self.settings.manual_control == "off":
            raise Refused(
                f"{what} needs MANUAL_CONTROL, which this service does not send (manual_control = off)"
            )
        self.require_link(now)
        self.require_armed(what)

    def _hold(
        self, kind: str, detail: str, wait: bool, tolerance: float, timeout_s: float, now: float
    ) -> Ticket:
        s = self.settings
        self.outbox += self.holds.stream(
            now, self.state, s.target_system, s.target_component
        )  # at once
        return self.holds.ticket(kind, detail, wait, tolerance, timeout_s, now)


def pose_transforms(tm: VehicleTelemetry) -> FrameTransforms | None:
    """ned -> base_link from the telemetry (local position when valid, else depth only)."""
    if not tm.attitude_valid:
        return None
    if tm.local_position_valid and tm.position_ned_m is not None:
        x, y, z = tm.position_ned_m
        if tm.depth_m is not None:
            z = tm.depth_m
    elif tm.depth_m is not None:
        x, y, z = 0.0, 0.0, tm.depth_m
    else:
        return None
    qx, qy, qz, qw = quaternion_from_matrix(rot_zyx(tm.roll_rad, tm.pitch_rad, tm.yaw_rad))
    return FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=Time.from_ns(tm.stamp_ns),
                parent_frame_id="ned",
                child_frame_id="base_link",
                translation=Vector3(x, y, z),
                rotation=Quaternion(qx, qy, qz, qw),
            )
        ]
    )
