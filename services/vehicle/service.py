"""The vehicle service's adapter: the MAVLink link, the timers and the bus around VehicleCore.

Reading is event-driven (``loop.add_reader`` on the link's descriptor), so COMMAND_ACKs and
telemetry are handled as they arrive; every rate and timeout follows the service clock (sim
time in a simulation), except what times the pilot, who lives in real time: the age of
``vehicle/manual`` input and of ``teleop/lease`` states is wall time (``time.monotonic``) and
the input timeout is a wall timer. A change of pilot input is sent as MANUAL_CONTROL at once
and restarts the 25 Hz stream. A dropped TCP/serial link is reopened with backoff; UDP never
closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub, mapping
from services.vehicle.commands import Outcome, PendingParam, Ticket
from services.vehicle.core import CoreSettings, Refused, VehicleCore, pose_transforms
from services.vehicle.goto import GotoGains
from services.vehicle.landing import LandingSettings
from services.vehicle.link import Codec, Transport, TransportClosed, make_transport, parse_endpoint
from services.vehicle.motion import NEUTRAL, Axes
from services.vehicle.origin import EkfOrigin
from services.vehicle.tether import MOTION_COMMANDS, TetherPolicy, TetherSettings
from services.vehicle.tether import step as tether_step
from shared.bus import Bus, CommandTimeout, Reject
from shared.bus.ratelimit import RateLimitedLog
from shared.clock import Clock
from shared.config import Config
from shared.messages import Accepted, Log, Time
from shared.messages.teleop import LeaseState
from shared.messages.tether import SurfaceHeartbeat
from shared.messages.vehicle import (
    ManualInput,
    MavlinkPacket,
    ParamReply,
    StatusText,
    VehicleParams,
)
from shared.runtime import Health
from shared.security.keys import KeyError_
from shared.security.mavlink_signing import read_key
from shared.topics import LOG, topic

log = logging.getLogger("seapick.vehicle")

TELEMETRY = topic("vehicle/telemetry")
TF = topic("vehicle/tf")
STATUSTEXT = topic("vehicle/statustext")
MAVLINK = topic("vehicle/mavlink")
MANUAL = topic("vehicle/manual")
LEASE = topic("teleop/lease")
TETHER = topic("vehicle/tether")
PARAMS = topic("vehicle/params")
SURFACE_HEARTBEAT = topic("teleop/{station}/heartbeat")
TETHER_HZ = 2.0
SUPERVISE_HZ = 20.0
MAX_BACKOFF_S = 10.0
# MAV_SEVERITY (0 EMERGENCY .. 7 DEBUG) -> foxglove.Log level (1 DEBUG .. 5 FATAL)
LOG_LEVEL = {0: 5, 1: 5, 2: 4, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}


def settings_from(config: Config) -> CoreSettings:
    fast, slow = config.fast_stream_hz, config.slow_stream_hz
    streams = tuple(
        (msgid, fast)
        for msgid in (
            mavlink.MAVLINK_MSG_ID_ATTITUDE,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,
        )
    ) + tuple(
        (msgid, slow)
        for msgid in (
            mavlink.MAVLINK_MSG_ID_SYS_STATUS,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
        )
    )
    return CoreSettings(
        target_system=config.target_system,
        target_component=config.target_component,
        gcs_sysid=config.gcs_sysid,
        link_timeout_s=config.link_timeout_s,
        command_timeout_s=config.command_timeout_s,
        command_retry_s=config.command_retry_s,
        manual_control=config.manual_control,
        manual_timeout_s=config.manual_timeout_s,
        manual_deadband=config.manual_deadband,
        lease_timeout_s=config.lease_timeout_s,
        depth_rate_hz=config.depth_rate_hz,
        heading_rate_hz=config.heading_rate_hz,
        settle_s=config.settle_s,
        max_depth_m=config.max_depth_m,
        seabed_tau_s=config.seabed_tau_s,
        goto_max_distance_m=config.goto_max_distance_m,
        goto_gains=GotoGains(
            kp_per_s=config.goto_kp,
            max_speed_m_s=config.goto_max_speed_m_s,
            kv_per_m_s=config.goto_kv,
            ki_per_m=config.goto_ki,
            thrust_expo=config.goto_thrust_expo,
        ),
        local_position_timeout_s=config.local_position_timeout_s,
        surface_pressure_pa=config.surface_pressure_pa,
        water_density_kg_m3=config.water_density_kg_m3,
        streams=streams if config.request_streams else (),
        heartbeat_hz=config.heartbeat_hz,
        read_params=config.read_params,
        ekf_origin=EkfOrigin(
            enabled=config.set_ekf_origin,
            lat_deg=config.origin_lat_deg,
            lon_deg=config.origin_lon_deg,
            alt_m=config.origin_alt_m,
            wait_s=config.origin_wait_s,
        ),
        seabed_memory_s=config.seabed_memory_s,
        seabed_memory_m=config.seabed_memory_m,
        landing=LandingSettings(
            contact_altitude_m=config.contact_altitude_m,
            release_altitude_m=config.release_altitude_m,
            still_speed_m_s=config.contact_still_m_s,
            contact_settle_s=config.contact_settle_s,
            descent_lead_m=config.descent_lead_m,
            land_timeout_s=config.land_timeout_s,
            lift_altitude_m=config.lift_altitude_m,
            lift_tolerance_m=config.lift_tolerance_m,
            lift_timeout_s=config.lift_timeout_s,
        ),
    )


def _signing_key(config: Config) -> bytes | None:
    """The MAVLink signing key ``mavlink_signing_key_file`` names (None: signing off)."""
    if not config.mavlink_signing_key_file:
        return None
    try:
        return read_key(config.mavlink_signing_key_file)
    except KeyError_ as exc:
        raise ValueError(f"vehicle: mavlink_signing_key_file: {exc}") from None


class VehicleService:
    def __init__(self, config: Config, bus: Bus, clock: Clock, health: Health) -> None:
        self.config, self.bus, self.clock, self.health = config, bus, clock, health
        try:
            self.endpoint = parse_endpoint(config.mavlink, config.baud)
        except ValueError as exc:
            raise ValueError(f"vehicle: mavlink = {config.mavlink!r}: {exc}") from None
        try:
            settings = settings_from(config)
        except ValueError as exc:
            raise ValueError(f"vehicle: {exc}") from None
        self.core = VehicleCore(settings)
        self.codec = Codec(
            config.gcs_sysid, config.gcs_compid, _signing_key(config), config.mavlink_link_id
        )
        self._rejected_seen = 0
        self.transport: Transport = make_transport(self.endpoint)
        self.loop = asyncio.get_running_loop()
        self._closed = asyncio.Event()
        self._reading = False
        self._next_tf_s = 0.0
        self._ratelog = RateLimitedLog(log)
        self._link_state = ""
        # MANUAL_CONTROL: the stream's next tick (service clock); the last send on a change
        # (wall); a change waiting out manual_change_hz; the input timeout's timer
        self._manual_period = 1.0 / config.manual_rate_hz
        self._manual_due = -float("inf")
        self._change_interval = 1.0 / config.manual_change_hz
        self._change_sent = -float("inf")
        self._deferred: asyncio.TimerHandle | None = None
        self._stale_timer: asyncio.TimerHandle | None = None
        # the tether-loss policy (services/vehicle/tether.py): surface heartbeats on wall time
        self.tether = TetherPolicy(TetherSettings.of(config), clock.now(), time.monotonic())
        self._tether_shown = ("", "")

    # -- life cycle ----------------------------------------------------------------------
    async def run(self) -> None:
        self._serve()
        self.bus.subscribe(MANUAL, self._on_manual)
        self.bus.subscribe(LEASE, self._on_lease)
        self.bus.subscribe(SURFACE_HEARTBEAT, self._on_surface_heartbeat)
        self.health.degraded(f"waiting for the autopilot on {self.endpoint}")
        tasks = [
            self._maintain_link(),
            self._every(TETHER_HZ, self._publish_tether),
            self._manual_stream(),
            self._every(SUPERVISE_HZ, self._supervise),
            self._every(self.config.telemetry_rate_hz, self._publish_telemetry),
        ]
        try:
            await asyncio.gather(*tasks)
        finally:
            self._shutdown()

    def _shutdown(self) -> None:
        for timer in (self._deferred, self._stale_timer):
            if timer is not None:
                timer.cancel()
        with contextlib.suppress(Exception):
            if self.core.motion.sent != NEUTRAL and self.config.manual_control != "off":
                self._send(mapping.manual_control(self.config.target_system, *NEUTRAL.as_tuple()))
        self._stop_reading()
        with contextlib.suppress(Exception):
            self.transport.shutdown()

    async def _every(self, rate_hz: float, work: Any) -> None:
        async for _ in self.clock.every(1.0 / rate_hz):
            try:
                work()
            except Exception:  # a bug in one tick must not stop the service
                self.health.count("errors")
                log.exception("periodic work failed")
            self._flush()

    # -- MANUAL_CONTROL ------------------------------------------------------------------
    async def _manual_stream(self) -> None:
        """The constant stream at ``manual_rate_hz`` on the service clock (drift-free; late
        ticks are skipped, not burst); a send on change moves the next tick a period on."""
        period = self._manual_period
        self._manual_due = self.clock.now()
        while True:
            due = self._manual_due
            if self.clock.now() >= due - 1e-4 * period:
                self._manual_tick(wall=None)
                if self.clock.now() - due < period:  # on time: keep the exact rate
                    self._manual_due = due + period
            await self.clock.sleep(self._manual_due - self.clock.now())

    def _manual_tick(self, wall: float | None) -> None:
        """Send the MANUAL_CONTROL in force now; the stream's next tick is a period from now."""
        now = self.clock.now()
        try:
            if self.tether.gcs_alive:  # MANUAL_CONTROL counts as a GCS heartbeat too
                self.core.manual_tick(now, time.monotonic() if wall is None else wall)
        except Exception:  # a bug in one tick must not stop the service
            self.health.count("errors")
            log.exception("manual tick failed")
        self._manual_due = now + self._manual_period
        self._flush()

    def _send_change(self, wall: float | None = None, limit: bool = True) -> None:
        """The input in force changed: send it at once (at most ``manual_change_hz`` when
        ``limit``; a change inside that interval goes out at its end)."""
        if self.config.manual_control == "off":
            return
        t = time.monotonic()
        if limit:
            wait = self._change_sent + self._change_interval - t
            if wait > 0:
                if self._deferred is None:
                    self._deferred = self.loop.call_later(wait, self._send_deferred)
                return
        self._change_sent = t
        if self._deferred is not None:
            self._deferred.cancel()
            self._deferred = None
        self.health.count("manual.on_change")
        self._manual_tick(wall)

    def _send_deferred(self) -> None:
        self._deferred = None
        self._send_change()

    def _arm_input_timeout(self) -> None:
        """One wall timer at the newest input's expiry (re-armed lazily when newer input came)."""
        if self._stale_timer is None:
            delay = self.core.motion.pilot.expires - time.monotonic()
            self._stale_timer = self.loop.call_later(max(delay, 0.0), self._on_input_timeout)

    def _on_input_timeout(self) -> None:
        self._stale_timer = None
        pilot = self.core.motion.pilot
        wall = time.monotonic()
        if wall < pilot.expires:  # newer input came since (or a hair early): wait for it
            self._arm_input_timeout()
            return
        if pilot.t == -float("inf"):
            return  # forgotten (lease change): already sent
        # the input just aged out: neutral (or the running move) now, not at the next tick
        self.health.count("manual.timeouts")
        self._send_change(wall=wall, limit=False)

    # -- the link ------------------------------------------------------------------------
    async def _maintain_link(self) -> None:
        backoff = self.config.reconnect_s
        while True:
            try:
                await asyncio.to_thread(self.transport.open)
            except Exception as exc:  # refused, no such device, ...: try again later
                self._ratelog.warning(
                    "open", f"cannot open the autopilot link {self.endpoint}: {exc}"
                )
                self.health.count("link.open_failures")
                await self.clock.sleep(backoff)
                backoff = min(backoff * 2, MAX_BACKOFF_S)
                continue
            backoff = self.config.reconnect_s
            self.codec.reset()
            self.health.count("link.opens")
            self._closed.clear()
            self.loop.add_reader(self.transport.fileno(), self._on_readable)
            self._reading = True
            await self._closed.wait()
            self._stop_reading()
            self.transport.close()
            await self.clock.sleep(backoff)

    def _stop_reading(self) -> None:
        if self._reading and self.transport.is_open:
            with contextlib.suppress(Exception):
                self.loop.remove_reader(self.transport.fileno())
        self._reading = False

    def _on_readable(self) -> None:
        try:
            data = self.transport.read()
        except TransportClosed as exc:
            log.warning("autopilot link closed: %s; reopening", exc)
            self.health.count("link.closed")
            self._stop_reading()
            self._closed.set()
            return
        if not data:
            return
        now, stamp = self.clock.now(), self.clock.now_ns()
        bad = self.codec.bad
        for msg in self.codec.decode(data):
            if self.config.publish_mavlink:
                self._publish_packet("rx", msg, bytes(msg.get_msgbuf()), stamp)
            try:
                text = self.core.receive(msg, now)
            except Exception as exc:  # a message we cannot make sense of: count, go on
                self.health.count("mavlink.errors")
                self._ratelog.warning(
                    "decode", f"cannot use {msg.get_type()}: {type(exc).__name__}: {exc}"
                )
                continue
            if text is not None:
                self._publish_text(text.severity, text.text, stamp)
        self._heartbeat(now)  # by vehicle time too: its uptime just moved on
        if self.codec.rejected != self._rejected_seen:
            self._rejected_seen = self.codec.rejected
            self._ratelog.warning(
                "unsigned",
                f"dropped unsigned or wrongly signed frames from the autopilot "
                f"({self.codec.rejected} so far; signing is on: does it hold our key?)",
            )
        if self.codec.bad != bad:
            self._ratelog.warning(
                "bad", f"dropped bad bytes on the autopilot link ({self.codec.bad} so far)"
            )
        self._flush()

    def _heartbeat(self, now: float) -> None:
        # no surface: no GCS HEARTBEAT, so ArduSub's own FS_GCS stays meaningful
        if self.tether.gcs_alive and self.core.heartbeat_due(now):
            self.core.heartbeat(now)

    def _send(self, msg: Any) -> None:
        data = self.codec.encode(msg)
        if self.transport.is_open and self.transport.write(data):
            self.health.count("mavlink.tx")
        else:
            self.health.count("mavlink.tx_dropped")
        if self.config.publish_mavlink:
            self._publish_packet("tx", msg, data, self.clock.now_ns())

    def _flush(self) -> None:
        for msg in self.core.take_outbox():
            self._send(msg)
        for note in self.core.take_notes():
            log.warning(note)

    # -- publishing ----------------------------------------------------------------------
    def _publish_packet(self, direction: str, msg: Any, data: bytes, stamp: int) -> None:
        self.bus.publish(
            MAVLINK,
            MavlinkPacket(
                stamp_ns=stamp,
                direction=direction,
                data=data,
                msgid=msg.get_msgId(),
                name=msg.get_type(),
                sysid=msg.get_srcSystem(),
                compid=msg.get_srcComponent(),
            ),
        )

    def _publish_text(self, severity: int, text: str, stamp: int) -> None:
        severity = min(max(severity, 0), 7)
        name = ardusub.severity_name(severity)
        self.health.count("statustext")
        self.health.count(f"statustext.{name.lower()}")
        if severity <= 4:  # WARNING and worse: the service's status shows the latest
            self.health.figures["statustext.last_warning_s"] = round(self.clock.now(), 3)
            if self.health.state == "ok":  # never hide why the service is degraded
                self.health.last_error = f"autopilot: {text}"
        self.bus.publish(
            STATUSTEXT,
            StatusText(
                stamp_ns=stamp,
                severity=severity,
                severity_name=name,
                text=text,
            ),
        )
        self.bus.publish(
            LOG,
            Log(
                timestamp=Time.from_ns(stamp),
                level=LOG_LEVEL[severity],
                message=text,
                name="autopilot",
            ),
            service=self.bus.service,
        )

    def _publish_telemetry(self) -> None:
        tm = self.core.telemetry(self.clock.now(), self.clock.now_ns())
        self.bus.publish(TELEMETRY, tm)
        now = self.clock.now()
        if now >= self._next_tf_s:
            tf = pose_transforms(tm)
            if tf is not None:
                self._next_tf_s = max(self._next_tf_s + 1.0 / self.config.tf_rate_hz, now - 1.0)
                self.bus.publish(TF, tf)
        if tm.heartbeat_age_s is not None:
            self.health.figures["heartbeat_age_s"] = round(tm.heartbeat_age_s, 3)

    def _publish_tether(self) -> None:
        t = self.tether
        self._tether_shown = (t.link, t.action)
        self.bus.publish(TETHER, t.message(self.clock.now(), time.monotonic(), self.clock.now_ns()))
        self.health.counters["tether.losses"] = t.losses

    def _publish_params(self) -> None:
        result = self.core.param_list.take_result()
        if result is None:
            return
        values, expected, complete = result
        self.bus.publish(
            PARAMS,
            VehicleParams(
                stamp_ns=self.clock.now_ns(), params=values, expected=expected, complete=complete
            ),
        )
        self.health.counters["params.read"] = len(values)
        log.info(
            "read %d of %d autopilot parameters%s (vehicle/params)",
            len(values),
            expected,
            "" if complete else ", incomplete",
        )

    def _supervise(self) -> None:
        now = self.clock.now()
        self.core.supervise(now)
        self._heartbeat(now)
        self._publish_params()
        for note in tether_step(self.tether, self.core, now, time.monotonic()):
            log.warning(note)
        if (self.tether.link, self.tether.action) != self._tether_shown:
            self._publish_tether()
        link = self.core.state.link
        if link.state != self._link_state:
            self._link_state = link.state
            if link.connected:
                self.health.ok()
                log.info("autopilot link up on %s", self.endpoint)
            elif link.state == "lost":
                self.health.degraded(link.reason(now))
        c = self.health.counters
        c["mavlink.rx"], c["mavlink.bad"], c["mavlink.unknown"] = (
            self.codec.received,
            self.codec.bad,
            self.codec.unknown,
        )
        if self.codec.signing:
            c["mavlink.signing.rejected"] = self.codec.rejected
            c["mavlink.signing.bad_signatures"] = self.codec.bad_signatures
            if not link.connected and self.codec.rejected:
                self.health.degraded(
                    f"autopilot frames rejected by MAVLink signing ({self.codec.rejected}): "
                    "set our key on the autopilot (SETUP_SIGNING)"
                )
        c["link.losses"], c["autopilot.reboots"] = link.losses, link.reboots
        c["streams.refused"] = self.core.stream_refusals
        c["streams.confirmed"] = len(self.core.streams.confirmed)
        c["streams.requests"] = self.core.streams.requests
        c["origin.sets"] = self.core.origin.sets
        c["manual.dropped"] = self.core.pilot_dropped
        c["lease.changes"] = self.core.lease.changes
        if self.core.lease.state is not None:
            self.health.figures["lease.epoch"] = float(self.core.lease.state.epoch)

    # -- the bus -------------------------------------------------------------------------
    def _on_surface_heartbeat(self, msg: SurfaceHeartbeat) -> None:
        self.tether.on_heartbeat(msg.station, time.monotonic())

    def _on_manual(self, msg: ManualInput) -> None:
        wall = time.monotonic()
        refused = self.tether.refusal("vehicle/manual")
        if refused:
            self.health.count("manual.tether_lost")
            self._ratelog.warning("tether", refused)
            return
        axes = Axes(msg.x, msg.y, msg.z, msg.r)
        verdict = self.core.on_pilot(axes, self.clock.now(), msg.source, wall)
        if verdict == "dropped":
            lease = self.core.lease.state
            assert lease is not None
            self._ratelog.warning(
                "lease",
                f"ignoring vehicle/manual from {msg.source or 'an unnamed source'!r}: the "
                f"control lease (epoch {lease.epoch}) is {lease.holder or 'nobody'}'s",
            )
        else:
            self._arm_input_timeout()
            if verdict == "changed":
                self._send_change()
        self._flush()

    def _on_lease(self, msg: LeaseState) -> None:
        if self.core.on_lease(msg, time.monotonic()):
            self._send_change(limit=False)  # the old holder's input is gone: neutral now
        self._flush()

    def _serve(self) -> None:
        def handler(name: str, work: Any) -> None:
            key = f"vehicle/cmd/{name}"

            async def answer(req: Any) -> Any:
                refused = self.tether.refusal(key) if name in MOTION_COMMANDS else None
                if refused:
                    raise Reject(refused)
                try:
                    result = work(req)
                    if asyncio.iscoroutine(result):
                        result = await result
                except Refused as exc:
                    raise Reject(exc.reason) from None
                finally:
                    self._flush()
                if isinstance(result, Ticket):
                    return self._reply(key, result, await self._settled(result))
                return result

            self.bus.serve(topic(key), answer)

        now = self.clock.now
        core = self.core
        handler("arm", lambda r: core.arm(True, r.force, now()))
        handler("disarm", lambda r: core.arm(False, r.force, now()))
        handler("set_mode", lambda r: core.set_mode(r.mode, now()))
        handler(
            "hold_depth",
            lambda r: self._hold(
                r,
                lambda: core.hold_depth(r.depth_m, now(), r.wait, r.tolerance_m, r.timeout_s),
                check=lambda: core.check_depth(r.depth_m),
            ),
        )
        handler(
            "hold_altitude",
            lambda r: self._hold(
                r,
                lambda: core.hold_altitude(r.altitude_m, now(), r.wait, r.tolerance_m, r.timeout_s),
            ),
        )
        handler(
            "hold_heading",
            lambda r: self._hold(
                r,
                lambda: core.hold_heading(
                    r.heading_rad, now(), r.wait, r.tolerance_rad, r.timeout_s
                ),
                modes=ardusub.ATTITUDE_TARGET_MODES,
            ),
        )
        handler(
            "release",
            lambda r: Accepted(
                stamp_ns=self.clock.now_ns(), detail=core.release(r.depth, r.heading, r.motion)
            ),
        )
        handler("move", lambda r: core.move(Axes(r.x, r.y, r.z, r.r), r.duration_s, now()))
        handler(
            "goto",
            lambda r: core.goto(r.north_m, r.east_m, r.tolerance_m, r.timeout_s, r.hold, now()),
        )
        handler("land", lambda r: core.land(r.action, r.down_thrust, r.max_descent_m_s, now()))
        handler("param", lambda r: core.param(r.name, r.value, now()))

    async def _hold(
        self,
        req: Any,
        start: Any,
        check: Any = None,
        modes: frozenset[int] = ardusub.DEPTH_HOLD_MODES,
    ) -> Ticket:
        """A hold request, switching to ALT_HOLD first when asked (``switch_mode``)."""
        if check is not None:
            check()  # refuse bad input before switching anything
        if req.switch_mode and self.core.state.custom_mode not in modes:
            self.core.require_armed("a hold")
            ticket = self.core.set_mode("ALT_HOLD", self.clock.now())
            self._flush()
            outcome = await self._settled(ticket)
            if outcome.verdict != "accepted":
                raise Refused(f"switching to ALT_HOLD first: {outcome.detail}")
        return start()

    async def _settled(self, ticket: Ticket) -> Outcome:
        fut: asyncio.Future[Outcome] = self.loop.create_future()
        ticket.when_done(lambda o: fut.done() or fut.set_result(o))
        self._flush()
        return await fut

    def _reply(self, key: str, ticket: Ticket, outcome: Outcome) -> Any:
        if outcome.verdict == "timeout":
            raise CommandTimeout(key, outcome.detail)
        if outcome.verdict == "rejected":
            raise Reject(outcome.detail)
        if isinstance(ticket, PendingParam):
            assert outcome.value is not None
            return ParamReply(stamp_ns=self.clock.now_ns(), name=ticket.param, value=outcome.value)
        return Accepted(stamp_ns=self.clock.now_ns(), detail=outcome.detail)


async def run(config: Config, bus: Bus, clock: Clock, health: Health) -> None:
    await VehicleService(config, bus, clock, health).run()
