"""The teleop service: input device -> core -> vehicle/manual and arm commands, the control
lease, and the surface page. The thin adapter around the pure parts (core, lease, armjog, hud).

Only the lease holder drives: it streams ``vehicle/manual`` at ``manual_rate_hz`` and sends a
stick change at once. A loop stalled longer than the lease timeout drops the lease (another
station may have taken it meanwhile), so a frozen-then-thawed station never drives on stale
input.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import socket
import time
from typing import Any

from services.teleop.armjog import ArmJog
from services.teleop.core import Neutral, Step, TeleopCore
from services.teleop.hud import Hud
from services.teleop.inputs import make_input
from services.teleop.lease import Change
from services.teleop.leasing import LeaseAgent
from services.teleop.mapping import load_mapping
from services.teleop.web.server import FrameHub, PageServer
from services.teleop.web.video import VideoHub
from shared.bus import Bus, CommandFailed, Reject
from shared.clock import Clock
from shared.config import Config
from shared.messages import CompressedImage, CompressedVideo, Empty, Health, Log
from shared.messages.arm import ArmGoto, ArmGripper
from shared.messages.mission import AbortRequest
from shared.messages.teleop import LeaseState, TeleopStatus
from shared.messages.tether import SurfaceHeartbeat
from shared.messages.vehicle import (
    ArmRequest,
    ManualInput,
    ReleaseRequest,
    SetModeRequest,
)
from shared.runtime import Health as HealthReport
from shared.topics import HEALTH, LOG, topic

log = logging.getLogger("seapick.teleop")

MANUAL = topic("vehicle/manual")
TELEMETRY = topic("vehicle/telemetry")
STATUSTEXT = topic("vehicle/statustext")
STATUS = topic("teleop/{station}/status")
HEARTBEAT = topic("teleop/{station}/heartbeat")
ARM_STATE = topic("manipulator/state")
IMAGE = topic("camera/{camera}/image")
VIDEO = topic("camera/{camera}/video")
SEQUENCER_STATE = topic("sequencer/state")
# actions any station may send; the others need the lease (they move the vehicle or arm)
ANYONE = {
    "mission_pause",
    "mission_abort",
    "take_lease",
    "camera_next",
    "camera_prev",
    "gain_up",
    "gain_down",
    "toggle_mode",
}


def default_station() -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]", "-", socket.gethostname())[:64]
    return name or "station"


def check_station(name: str) -> str:
    """A station id is one key segment (teleop/<station>/...)."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", name):
        raise ValueError(f"station {name!r}: use 1-64 letters, digits, '_', '.' or '-'")
    return name


class Teleop:
    def __init__(self, config: Config, bus: Bus, clock: Clock, health: HealthReport) -> None:
        self.config, self.bus, self.clock, self.health = config, bus, clock, health
        self.station = check_station(config.station or default_station())
        self.mapping = load_mapping(config.mapping_file)
        self.input = make_input(config)
        self.core = TeleopCore(
            self.mapping,
            gain=config.gain,
            gain_step=config.gain_step,
            arm_speed_m_s=config.arm_speed_m_s,
            recentre_s=config.recentre_s,
        )
        self.lease = LeaseAgent(
            bus, clock, self.station, config.lease_timeout_s, self._lease_changed, self._lease_state
        )
        self.jog = ArmJog()
        self.hud = Hud(self.station, list(config.cameras))
        self.frames = FrameHub()
        self.video = VideoHub()
        self.camera = config.cameras[0] if config.cameras else ""
        self.manual = Neutral
        self.gripper = ""
        self.last_action = ""
        self.last_error = ""
        self.page: PageServer | None = None
        self._stream_due = 0.0  # the next 25 Hz send (a change is sent at once and moves it)
        self._arm_sent_at = -1.0
        self._arm_pending = False
        self._arm_target_sent: tuple[float, ...] | None = None
        self._status_key: tuple[Any, ...] = ()
        self._tasks: set[asyncio.Task[Any]] = set()

    def _spawn(self, coro: Any) -> None:
        """Run a command without holding up the control loop."""
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._done)

    def _done(self, task: asyncio.Task[Any]) -> None:
        self._tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            log.error("teleop task failed: %r", task.exception())

    # -- outputs ---------------------------------------------------------------------------
    def _publish_manual(self, axes: tuple[int, int, int, int]) -> None:
        x, y, z, r = axes
        self.bus.publish(
            MANUAL,
            ManualInput(stamp_ns=self.clock.now_ns(), x=x, y=y, z=z, r=r, source=self.station),
        )
        self.manual = axes
        self.health.count("manual.sent")

    def status(self) -> TeleopStatus:
        target = self.jog.target
        return TeleopStatus(
            stamp_ns=self.clock.now_ns(),
            station=self.station,
            holds_lease=self.lease.mine,
            mode=self.core.mode,
            input=getattr(self.input, "kind", "none"),
            input_name=self.core.name if self.core.connected else "",
            input_connected=self.core.connected,
            recentre_required=self.core.connected and self.core.recentre_required,
            gain=self.core.gain,
            camera=self.camera,
            manual=self.manual if self.lease.mine else Neutral,
            arm_target_m=None if target is None else tuple(round(float(v), 5) for v in target),
            arm_target_clamped=self.jog.clamped,
            gripper=self.gripper,  # type: ignore[arg-type]
            last_action=self.last_action,
            last_error=self.last_error,
            page_url=self.page.url if self.page else "",
        )

    def _publish_status(self) -> None:
        msg = self.status()
        self.hud.on_station(msg, time.monotonic())
        self.bus.publish(STATUS, msg, station=self.station)

    def _status_changed(self) -> bool:
        key = (
            self.lease.mine,
            self.core.mode,
            self.core.connected,
            self.core.recentre_required,
            self.core.gain,
            self.camera,
            self.gripper,
            self.last_action,
            self.last_error,
        )
        changed = key != self._status_key
        self._status_key = key
        return changed

    def note(self, level: str, text: str) -> None:
        """Tell the operator: the page's alerts and the service log."""
        self.hud.alert(level, text, self.station, self.clock.now_ns())
        getattr(log, "warning" if level != "info" else "info")("%s", text)

    # -- the control loop ------------------------------------------------------------------
    async def control(self) -> None:
        period = 1.0 / self.config.poll_hz
        stream = 1.0 / self.config.manual_rate_hz
        last = time.monotonic()
        while True:
            now = time.monotonic()
            if now - last > self.config.lease_timeout_s:  # frozen: another may drive now
                self.lease.release(f"{self.station} stalled for {now - last:.1f} s")
            last = now
            try:
                pad = self.input.poll(now)
            except Exception as exc:  # a device error: neutral, keep serving the page
                self.health.degraded(f"input: {exc}")
                log.exception("input poll failed")
                pad = None
            step = self.core.step(pad, now) if pad is not None else Step()
            for text in step.events:
                self.note("warning" if "disconnected" in text else "info", text)
            for action in step.actions:
                self.act(action)
            if self.core.mode == "arm":
                self._jog(step, now)
            if self.lease.mine:
                if step.manual != self.manual:
                    self._publish_manual(step.manual)
                    self._stream_due = now + stream
                elif now >= self._stream_due:
                    self._publish_manual(step.manual)
                    # a fixed schedule keeps the average at the rate; far behind: start again
                    late = now - self._stream_due > stream
                    self._stream_due = now + stream if late else self._stream_due + stream
            if self._status_changed():
                self._publish_status()
            await asyncio.sleep(max(0.0, period - (time.monotonic() - now)))

    def _jog(self, step: Step, now: float) -> None:
        if step.arm_velocity_m_s is not None and self.lease.mine:
            self.jog.step(step.arm_velocity_m_s, 1.0 / self.config.poll_hz)
        target = self.jog.target
        if (
            target is not None
            and self.lease.mine
            and not self._arm_pending
            and now - self._arm_sent_at >= 1.0 / self.config.arm_send_hz
            and tuple(target) != self._arm_target_sent
        ):
            self._arm_sent_at, self._arm_pending = now, True
            self._arm_target_sent = tuple(target)
            goto = ArmGoto(
                point_m=[float(v) for v in target], speed_m_s=min(0.1, self.config.arm_speed_m_s)
            )
            self._spawn(self._command("goto", "manipulator/cmd/goto", goto, quiet=True))
        if step.gripper is not None and self.lease.mine:
            self.gripper = "open" if step.gripper == "open" else "closed"
            self._spawn(
                self._command(
                    f"gripper {step.gripper}",
                    "manipulator/cmd/gripper",
                    ArmGripper(action=step.gripper),
                )
            )

    # -- actions ---------------------------------------------------------------------------
    def act(self, action: str) -> None:
        self.last_action = action
        if action not in ANYONE and not self.lease.mine:
            self.note(
                "warning",
                f"{action}: this station does not hold the lease ({self.lease.holder or 'nobody'} does)",
            )
            return
        v = self.hud.vehicle
        if action == "toggle_mode" and self.core.mode == "arm":
            arm = self.hud.arm
            start = (arm.setpoint_m or arm.tip_estimate_m) if arm is not None else None
            self.jog.start(start if start and len(start) == 3 else None)
            self._arm_target_sent = tuple(self.jog.target) if self.jog.target is not None else None
        elif action in ("camera_next", "camera_prev"):
            cams = self.hud.cameras
            if cams:
                i = cams.index(self.camera) if self.camera in cams else 0
                self.camera = cams[(i + (1 if action == "camera_next" else -1)) % len(cams)]
        elif action == "take_lease":
            self._spawn(self._take_noted())
        elif action in ("arm", "disarm"):
            self._spawn(self._command(action, f"vehicle/cmd/{action}", ArmRequest()))
        elif action == "depth_hold":
            if v is not None and v.mode == "ALT_HOLD":
                self._spawn(self._to_manual())
            else:
                self._spawn(
                    self._command(
                        "depth hold", "vehicle/cmd/set_mode", SetModeRequest(mode="ALT_HOLD")
                    )
                )
        elif action == "manual":
            self._spawn(self._to_manual())
        elif action == "mission_pause":
            m = self.hud.mission
            if m is not None and m.paused:
                self._spawn(self._command("mission resume", "sequencer/cmd/resume", Empty()))
            else:
                self._spawn(self._command("mission pause", "sequencer/cmd/pause", Empty()))
        elif action == "mission_abort":
            req = AbortRequest(reason=f"operator abort from station {self.station}")
            self._spawn(self._command("mission abort", "sequencer/cmd/abort", req))

    async def _to_manual(self) -> None:
        await self._command(
            "release depth",
            "vehicle/cmd/release",
            ReleaseRequest(heading=False, motion=False),
            quiet=True,
        )
        await self._command("manual mode", "vehicle/cmd/set_mode", SetModeRequest(mode="MANUAL"))

    async def _command(self, what: str, key: str, request: Any, quiet: bool = False) -> Any:
        try:
            reply = await self.bus.arequest(
                topic(key), request, timeout=self.config.command_timeout_s
            )
        except CommandFailed as exc:
            self.last_error = f"{what}: {exc.reason}"
            self.note("warning", f"{what} refused: {exc.reason}")
            return None
        finally:
            if key == "manipulator/cmd/goto":
                self._arm_pending = False
        self.health.count("commands.ok")
        if not quiet:
            detail = getattr(reply, "detail", "")
            self.note("info", f"{what}: done" + (f" ({detail})" if detail else ""))
        return reply

    # -- the lease -------------------------------------------------------------------------
    def _lease_changed(self, change: Change) -> None:
        self.note("warning", change.text)
        if change.lost and self.manual != Neutral:
            with contextlib.suppress(Exception):  # our last word to the vehicle: neutral
                self.bus.publish(
                    MANUAL, ManualInput(stamp_ns=self.clock.now_ns(), source=self.station)
                )
            self.manual = Neutral
        self._publish_status()

    async def _take_noted(self) -> None:
        try:
            await self.lease.take()
        except Reject as exc:
            self.note("warning", f"take control: {exc.reason}")

    async def status_loop(self) -> None:
        if self.config.auto_acquire:
            await asyncio.sleep(self.config.lease_timeout_s)  # listen for a holder first
            self.lease.acquire_if_vacant(f"{self.station} started and nobody held it")
        period = 1.0 / self.config.status_hz
        while True:
            if self.lease.mine:
                self.lease.publish()
            self._publish_status()
            self.hud.check(time.monotonic(), self.clock.now_ns())
            self.health.figures["gain"] = self.core.gain
            await asyncio.sleep(period)

    async def heartbeat_loop(self) -> None:
        """The surface heartbeat at ``status_hz``: without it the vehicle's tether-loss policy
        acts (services/vehicle/tether.py)."""
        period = 1.0 / self.config.status_hz
        seq = 0
        while True:
            beat = SurfaceHeartbeat(
                stamp_ns=self.clock.now_ns(), station=self.station, seq=seq, period_s=period
            )
            self.bus.publish(HEARTBEAT, beat, station=self.station)
            seq += 1
            await asyncio.sleep(period)

    # -- the page --------------------------------------------------------------------------
    def _lease_state(self, state: LeaseState) -> None:
        self.hud.on_lease(state)

    async def page_take(self, args: dict[str, Any]) -> dict[str, Any]:
        try:
            reply = await self.lease.take("from the page")
        except Reject as exc:
            raise ValueError(exc.reason) from None
        return {"detail": reply.detail, "holder": reply.holder}

    async def page_release(self, args: dict[str, Any]) -> dict[str, Any]:
        if not self.lease.mine:
            raise ValueError("this station does not hold the lease")
        self.lease.release("released from the page")
        return {"detail": "released", "holder": ""}

    async def page_camera(self, args: dict[str, Any]) -> dict[str, Any]:
        name = args.get("name")
        if name not in self.hud.cameras:
            raise ValueError(f"no camera {name!r} (have: {', '.join(self.hud.cameras)})")
        self.camera = name
        return {"detail": f"camera {name}", "camera": name}

    def snapshot(self) -> dict[str, Any]:
        self.hud.me = self.status()
        return self.hud.snapshot(time.monotonic())

    # -- wiring ----------------------------------------------------------------------------
    def subscribe(self) -> None:
        bus, hud = self.bus, self.hud
        bus.subscribe(
            TELEMETRY, lambda m: hud.on_telemetry(m, time.monotonic(), self.clock.now_ns())
        )
        bus.subscribe(ARM_STATE, lambda m: hud.on_arm(m, time.monotonic()), latest=True)
        bus.subscribe(SEQUENCER_STATE, lambda m: hud.on_mission(m, time.monotonic()))
        bus.subscribe(STATUSTEXT, hud.on_statustext)
        bus.subscribe(STATUS, self._on_station)
        bus.subscribe(LOG, self._on_log, with_key=True)
        bus.subscribe(HEALTH, self._on_health)
        for name in self.config.cameras:
            bus.subscribe(IMAGE, self._on_image, latest=True, with_key=True, camera=name)
            # every unit (a P-frame needs the ones before it); the hub skips for slow viewers
            bus.subscribe(VIDEO, self._on_video, with_key=True, camera=name)
        self.lease.serve()

    def _on_station(self, msg: TeleopStatus) -> None:
        if msg.station != self.station:
            self.hud.on_station(msg, time.monotonic())

    def _on_log(self, msg: Log, key: str) -> None:
        source = key.split("/")[2]
        if source != self.bus.service:
            self.hud.on_log(msg, source)

    def _on_health(self, msg: Health) -> None:
        if msg.service != self.bus.service:
            self.hud.on_health(msg)

    def _on_image(self, msg: CompressedImage, key: str) -> None:
        camera = key.split("/")[3]
        self.frames.put(camera, msg.data, msg.format)
        self.hud.on_frame(camera, msg.sequence, time.monotonic())
        self.health.count(f"frames.{camera}")

    def _on_video(self, msg: CompressedVideo, key: str) -> None:
        camera = key.split("/")[3]
        if msg.format != "h264":
            return  # the page plays H.264 only; this camera stays on its JPEGs
        self.video.put(camera, msg.data, msg.stamp_ns)
        self.hud.on_video(camera, time.monotonic())
        self.health.count(f"video.{camera}")


async def run(config: Config, bus: Bus, clock: Clock, health: HealthReport) -> None:
    t = Teleop(config, bus, clock, health)
    t.subscribe()
    if config.page:
        t.page = PageServer(
            t.snapshot,
            lambda: t.hud.version,
            t.frames,
            {"lease/take": t.page_take, "lease/release": t.page_release, "camera": t.page_camera},
            config.http_host,
            config.http_port,
            video=t.video,
        )
        try:
            await t.page.start()
        except OSError as exc:
            t.input.close()
            where = f"{config.http_host}:{config.http_port}"
            raise RuntimeError(
                f"cannot serve the surface page on {where}: {exc.strerror or exc}"
            ) from None
        log.warning("surface page: %s (station %s)", t.page.url, t.station)
    health.ok()
    tasks = [
        asyncio.create_task(t.control()),
        asyncio.create_task(t.status_loop()),
        asyncio.create_task(t.heartbeat_loop()),
    ]
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_EXCEPTION)
        for task in done:
            task.result()
    finally:
        for task in (*tasks, *t._tasks):
            task.cancel()
        if t.lease.mine:
            with contextlib.suppress(Exception):  # leaving: neutral, and say the lease is free
                bus.publish(MANUAL, ManualInput(stamp_ns=clock.now_ns(), source=t.station))
                t.lease.release(f"{t.station} stopped")
        if t.page is not None:
            await t.page.close()
        t.input.close()
