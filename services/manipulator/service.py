"""The manipulator service: the bus and the serial port wired to the pure controller.

Tasks on the one loop: the control tick (``control_hz``: open/reopen the port, handshake,
Eq. 15 re-compensation, a SETPOINTS frame), the state publisher (``state_hz``) and the Foxglove
scene/frames (``viz_hz``). Serial bytes arrive through ``add_reader`` (serial_port.py). A
command's first setpoint frame is written from its handler, before the reply. On stop
(SIGTERM) the driver is sent VENT; if the process dies instead, the driver's watchdog vents.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging

from services.manipulator.controller import ArmController, ControllerConfig, Event, Refused
from services.manipulator.driver import DriverSession
from services.manipulator.motion import Planner
from services.manipulator.report import arm_state, estimate, scene, transforms
from services.manipulator.serial_port import SerialPort
from shared.bus import Bus, Reject
from shared.clock import Clock
from shared.config import Config
from shared.kinematics import DEFAULT_GEOMETRY, default_calibration, load_calibration
from shared.kinematics.calibration import calibrated_geometry
from shared.messages import (
    ArmCommandReply,
    ArmGoto,
    ArmGripper,
    ArmStop,
    ArmTrajectory,
    ArmVent,
    TetherState,
    VehicleTelemetry,
)
from shared.runtime import Health
from shared.topics import topic

STATE = topic("manipulator/state")
SCENE = topic("manipulator/scene")
TF = topic("manipulator/tf")
GOTO = topic("manipulator/cmd/goto")
TRAJECTORY = topic("manipulator/cmd/trajectory")
GRIPPER = topic("manipulator/cmd/gripper")
STOP = topic("manipulator/cmd/stop")
VENT = topic("manipulator/cmd/vent")
TELEMETRY = topic("vehicle/telemetry")
TETHER = topic("vehicle/tether")
log = logging.getLogger("seapick.manipulator")


def build_controller(config: Config) -> ArmController:
    """The controller for a checked config section (raises ValueError naming a bad value)."""
    if config.calibration:
        calibration = load_calibration(config.calibration)
        geometry = calibrated_geometry(calibration, DEFAULT_GEOMETRY)
    else:
        calibration, geometry = default_calibration(), DEFAULT_GEOMETRY
    calibration.check_geometry(geometry)
    cfg = ControllerConfig(
        arm_channels=tuple(config.channels), gripper_channel=config.gripper_channel,
        control_period_s=1.0 / config.control_hz, depth_max_age_s=config.depth_max_age_s,
        mount_m=(config.mount_x_m, config.mount_y_m, config.mount_z_m),
        water_density_kg_m3=config.water_density_kg_m3,
        differential_max_pa=tuple(calibration.differential_limits_pa),
        depth_margin_m=config.depth_margin_m, depth_lead_s=config.depth_lead_s,
        default_speed_m_s=config.default_speed_m_s,
        max_speed_m_s=config.max_speed_m_s, gripper_close_pa=config.gripper_close_pa,
        gripper_max_pa=config.gripper_max_pa, settle_tolerance_pa=config.settle_tolerance_pa,
        settle_timeout_s=config.settle_timeout_s,
    )  # fmt: skip
    return ArmController(cfg, Planner(geometry, calibration, cfg.acceptance()))


class Manipulator:
    def __init__(self, config: Config, bus: Bus, clock: Clock, health: Health) -> None:
        self.config, self.bus, self.clock, self.health = config, bus, clock, health
        self.ctrl = build_controller(config)
        self.calibration = self.ctrl.planner.calibration
        self.session = DriverSession(config.hello_period_s, config.readback_timeout_s)
        self.path = config.port.replace("{vehicle}", bus.vehicle)
        self.port = SerialPort(self.path, config.baud, asyncio.get_running_loop(),
                               self._on_data, self._on_lost)  # fmt: skip
        self.waiters: dict[int, asyncio.Future[Event]] = {}
        self._readbacks = 0
        self._next_open_s = 0.0
        self._link = "disconnected"
        self._estimate = None  # the model's tip and backbone, refreshed at state_hz
        self.tether_lost = ""  # why, while vehicle/tether says the tether is lost

    # -- serial ------------------------------------------------------------------------------
    def _on_data(self, data: bytes) -> None:
        now = self.clock.now()
        self.session.receive(data, now, self.clock.monotonic())
        if self.session.readbacks != self._readbacks and self.session.readback is not None:
            self._readbacks = self.session.readbacks
            self.ctrl.set_measured(self.session.readback.pressures_pa, now)
        self._sync_link()

    def _on_lost(self, reason: str) -> None:
        self.session.closed(reason)
        self.health.count("link_lost")
        self._next_open_s = self.clock.now() + self.config.reconnect_s
        self._sync_link()

    def _sync_link(self) -> None:
        state = self.session.state
        if state != self._link:
            why = f" ({self.session.fault})" if self.session.fault else ""
            level = logging.INFO if state == "connected" else logging.WARNING
            log.log(level, "driver link %s -> %s%s", self._link, state, why)
            self._link = state
        self.ctrl.set_link(state)
        self._resolve()

    def _send(self, frame: bytes) -> None:
        if self.port.write(frame):
            self.health.count("frames_out")

    def _send_setpoints(self) -> None:
        if self.session.connected:
            self._send(self.session.setpoints(self.ctrl.gauge_pa))
        self._resolve()

    def _resolve(self) -> None:
        for ev in self.ctrl.take_events():
            fut = self.waiters.pop(ev.command_id, None)
            if fut is not None and not fut.done():
                fut.set_result(ev)

    # -- loops -------------------------------------------------------------------------------
    async def control(self) -> None:
        async for _ in self.clock.every(1.0 / self.config.control_hz):
            now = self.clock.now()
            if not self.port.is_open and now >= self._next_open_s:
                problem = self.port.open()
                if problem:
                    self.session.fault = problem
                    self._next_open_s = now + self.config.reconnect_s
                else:
                    self.session.opened(now, self.clock.monotonic())
            self.port.read_pending()
            for frame in self.session.poll(now, self.clock.monotonic()):
                self._send(frame)
            self._sync_link()
            self.ctrl.tick(now)
            self._send_setpoints()

    async def publish_state(self) -> None:
        async for _ in self.clock.every(1.0 / self.config.state_hz):
            now = self.clock.now()
            est = self._estimate = estimate(
                self.ctrl, self.calibration, self.config.backbone_points
            )
            state = arm_state(self.ctrl, self.session, self.path, now, self.clock.now_ns(), est)
            self.bus.publish(STATE, state)
            self.health.figures["depth_m"] = round(state.depth_m, 3)
            if state.motion_allowed:
                self.health.ok()
            else:
                self.health.degraded(state.refuse_reason)

    async def publish_viz(self) -> None:
        mount = (self.config.mount_x_m, self.config.mount_y_m, self.config.mount_z_m)
        async for _ in self.clock.every(1.0 / self.config.viz_hz):
            stamp = self.clock.now_ns()
            est = self._estimate
            self.bus.publish(SCENE, scene(self.ctrl, est, stamp))
            self.bus.publish(TF, transforms(mount, None if est is None else est[0], stamp))

    # -- commands ----------------------------------------------------------------------------
    def _refused(self, exc: Refused) -> Reject:
        self.health.count("refused")
        return Reject(exc.reason)

    async def _answer(self, cid: int, wait: bool, reply: ArmCommandReply) -> ArmCommandReply:
        fut = asyncio.get_running_loop().create_future() if wait else None
        if fut is not None:
            self.waiters[cid] = fut
        self._send_setpoints()  # the first setpoint frame goes out now, before the reply
        if fut is None:
            return reply
        ev = await fut
        if not ev.ok:
            raise Reject(f"command {cid} aborted: {ev.detail}")
        reply.detail, reply.motion, reply.stamp_ns = ev.detail, self.ctrl.mode, self.clock.now_ns()
        return reply

    def _check_tether(self, what: str) -> None:
        if self.tether_lost:
            self.health.count("refused")
            done = "vented" if self.config.arm_on_tether_loss == "vent" else "holding"
            raise Reject(f"{what} refused: {self.tether_lost}; the arm is {done} until it is back")

    def on_tether(self, msg: TetherState) -> None:
        """The vehicle's tether state: on a loss hold or vent (``arm_on_tether_loss``)."""
        lost = msg.link == "lost"
        if lost and not self.tether_lost:
            why = f"the tether is lost ({msg.reason or 'no surface heartbeat'})"
            if self.config.arm_on_tether_loss == "vent":
                self.on_vent(ArmVent(reason=why))
            else:
                self.ctrl.stop(why)
                self._resolve()
            log.warning("%s: arm %s", why, self.config.arm_on_tether_loss)
            self.tether_lost = why
        elif not lost and self.tether_lost:
            log.warning("the tether is back: arm commands accepted again")
            self.tether_lost = ""

    async def on_goto(self, req: ArmGoto) -> ArmCommandReply:
        self._check_tether("goto")
        try:
            cid, motion = self.ctrl.goto(req.point_m, req.speed_m_s, self.clock.now())
        except Refused as exc:
            raise self._refused(exc) from None
        reply = ArmCommandReply(stamp_ns=self.clock.now_ns(), command_id=cid, motion=self.ctrl.mode,
                                points=len(motion), duration_s=motion.duration_s,
                                detail=f"moving to {_mm(req.point_m)} mm")  # fmt: skip
        return await self._answer(cid, req.wait, reply)

    async def on_trajectory(self, req: ArmTrajectory) -> ArmCommandReply:
        self._check_tether("trajectory")
        try:
            cid, motion = self.ctrl.trajectory(
                req.kind, req.points_m, req.speed_m_s, self.clock.now(), spacing_m=req.spacing_m,
                center_xy_m=tuple(req.center_xy_m), clockwise=req.clockwise,
                approach_speed_m_s=req.approach_speed_m_s)  # fmt: skip
        except Refused as exc:
            raise self._refused(exc) from None
        approach = f" after a {motion.path_start_s:.2f} s approach" if motion.path_start_s else ""
        reply = ArmCommandReply(stamp_ns=self.clock.now_ns(), command_id=cid, motion=self.ctrl.mode,
                                points=len(motion), duration_s=motion.duration_s,
                                detail=f"{req.kind} of {len(motion)} points{approach}")  # fmt: skip
        return await self._answer(cid, req.wait, reply)

    async def on_gripper(self, req: ArmGripper) -> ArmCommandReply:
        self._check_tether("gripper")
        try:
            cid = self.ctrl.gripper(req.action == "close", self.clock.now())
        except Refused as exc:
            raise self._refused(exc) from None
        self.ctrl.tick(self.clock.now())
        reply = ArmCommandReply(stamp_ns=self.clock.now_ns(), command_id=cid, motion=self.ctrl.mode,
                                detail=f"gripper {self.ctrl.gripper_mode}")  # fmt: skip
        return await self._answer(cid, req.wait, reply)

    def on_stop(self, req: ArmStop) -> ArmCommandReply:
        cid = self.ctrl.stop(req.reason)
        self._resolve()
        return ArmCommandReply(
            stamp_ns=self.clock.now_ns(),
            command_id=cid,
            motion=self.ctrl.mode,
            detail="holding" if self.ctrl.mode != "vented" else "vented",
        )

    def on_vent(self, req: ArmVent) -> ArmCommandReply:
        cid = self.ctrl.vent(req.reason or "vent command")
        self.health.count("vents")
        if self.session.connected:
            self._send(self.session.vent())
            detail = "every channel vented"
        else:
            detail = f"driver link {self.session.state}: its watchdog vents within 500 ms"
        self._resolve()
        return ArmCommandReply(
            stamp_ns=self.clock.now_ns(), command_id=cid, motion="vented", detail=detail
        )

    def on_telemetry(self, msg: VehicleTelemetry) -> None:
        stamp_s = msg.stamp_ns / 1e9 if msg.stamp_ns else self.clock.now()
        attitude = (msg.roll_rad, msg.pitch_rad) if msg.attitude_valid else (None, None)
        self.ctrl.set_depth(msg.depth_m, stamp_s, msg.depth_rate_m_s, *attitude)

    def vent_on_exit(self) -> None:
        with contextlib.suppress(Exception):
            if self.session.connected:
                self.port.write(self.session.vent())
        self.port.close()


def _mm(p) -> str:
    return "(" + ", ".join(f"{v * 1e3:.1f}" for v in p) + ")"


async def run(config: Config, bus: Bus, clock: Clock, health: Health) -> None:
    m = Manipulator(config, bus, clock, health)
    bus.subscribe(TELEMETRY, m.on_telemetry)
    bus.subscribe(TETHER, m.on_tether)
    for t, handler in ((GOTO, m.on_goto), (TRAJECTORY, m.on_trajectory), (GRIPPER, m.on_gripper),
                       (STOP, m.on_stop), (VENT, m.on_vent)):  # fmt: skip
        bus.serve(t, handler)
    health.degraded("starting: no driver link yet")
    try:
        await asyncio.gather(m.control(), m.publish_state(), m.publish_viz())
    finally:
        m.vent_on_exit()
