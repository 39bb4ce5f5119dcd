"""The mission API's building blocks: the vehicle and the arm, one bus command each.

``rov.vehicle`` and ``rov.arm`` are these. Each call sends one command of the vehicle or
manipulator service (shared/topics) and returns when it is answered; a refusal raises
``MissionError`` with the service's reason. Timeouts are in service time (sim time in a
simulation); the bus request's own (wall) timeout is scaled by the clock's speed.

Arguments are checked (checks.py) before anything is sent; ``_call`` is the one place that
talks to the bus, so the dry run (dryrun.py) runs these very calls and only records there.
"""

from __future__ import annotations

import asyncio
import math
import time
from typing import Any

import shared.messages as messages
from services.sequencer import checks
from services.sequencer.checks import MissionError
from shared.bus import CommandFailed, CommandUnavailable
from shared.messages import (
    ArmGoto,
    ArmGripper,
    ArmRequest,
    ArmState,
    ArmStop,
    ArmTrajectory,
    ArmVent,
    GotoRequest,
    HoldAltitudeRequest,
    HoldDepthRequest,
    HoldHeadingRequest,
    MoveRequest,
    ReleaseRequest,
    SetModeRequest,
    VehicleTelemetry,
)
from shared.topics import topic

WALL_MARGIN_S = 3.0
LAND = "vehicle/cmd/land"
RELINK_WALL_S = 8.0  # a command that failed while its link was down is sent again once it is back


def wall_timeout(clock: Any, sim_s: float) -> float:
    """Wall seconds to wait for something that takes ``sim_s`` of service time. In lockstep
    the speed asked is a ceiling a loaded machine may be far from (beside two busy loops a
    land command's answer took longer than its 10 s at 10x, 4 s of wall), and a stalled
    participant stalls time for everyone: wait as if in real time."""
    speed = max(float(getattr(clock, "speed", 1.0)), 1e-3)
    if getattr(clock, "lockstep", None) is not None:
        speed = min(speed, 1.0)
    return sim_s / speed + WALL_MARGIN_S


class LandUnavailable(MissionError):
    """The vehicle service does not offer ``vehicle/cmd/land`` (yet): the mission hovers."""


def _land_topic() -> Any:
    """``vehicle/cmd/land`` and its request type (VehicleLand), or None while the vehicle
    service and shared/messages do not have them."""
    try:
        key = topic(LAND)
    except (KeyError, ValueError):
        return None
    return key if getattr(messages, "VehicleLand", None) is not None else None


class _Link:
    def __init__(self, bus: Any, clock: Any) -> None:
        self.bus, self.clock = bus, clock
        self.heard_at = 0.0  # monotonic time of the service's newest message

    def link_up(self) -> bool:
        """Whether the service's own link (autopilot, driver) is up now."""
        return True

    async def _call(self, key: str, request: Any, sim_timeout_s: float = 5.0) -> Any:
        """Send one command; if it failed while the link was down (a busy machine, a
        reconnecting driver) or while nothing served it (the service crashed and is being
        restarted), send it once more when the service is back with its link up."""
        for attempt in (1, 2):
            failed_at = time.monotonic()
            try:
                return await self.bus.arequest(
                    topic(key), request, timeout=wall_timeout(self.clock, sim_timeout_s)
                )
            except CommandFailed as exc:
                # the last message we have came from the process that died: wait for news
                gone = isinstance(exc, CommandUnavailable)
                retry = attempt == 1 and (gone or not self.link_up())
                if not retry or not await self._relink(failed_at if gone else None):
                    raise MissionError(f"{key}: {exc.reason}") from None

    async def _relink(self, heard_after: float | None = None) -> bool:
        deadline = time.monotonic() + RELINK_WALL_S
        while time.monotonic() < deadline:
            if self.link_up() and (heard_after is None or self.heard_at > heard_after):
                return True
            await asyncio.sleep(0.05)
        return False


class VehicleLink(_Link):
    """``rov.vehicle``: arm, modes, depth, altitude, heading, motion, goto; ``telemetry``."""

    def __init__(self, bus: Any, clock: Any, max_depth_m: float) -> None:
        super().__init__(bus, clock)
        self.max_depth_m = max_depth_m
        self._telemetry: VehicleTelemetry | None = None

    @property
    def telemetry(self) -> VehicleTelemetry | None:
        return self._telemetry

    @telemetry.setter
    def telemetry(self, msg: VehicleTelemetry | None) -> None:
        self._telemetry, self.heard_at = msg, time.monotonic()

    async def arm(self) -> None:
        await self._call("vehicle/cmd/arm", ArmRequest(), 10.0)

    async def disarm(self) -> None:
        await self._call("vehicle/cmd/disarm", ArmRequest(), 10.0)

    async def set_mode(self, mode: str) -> None:
        await self._call("vehicle/cmd/set_mode", SetModeRequest(mode=checks.mode(mode)), 10.0)

    async def hold_depth(
        self, depth_m: float, wait: bool = True, tolerance_m: float = 0.1, timeout_s: float = 60.0
    ) -> None:
        req = HoldDepthRequest(
            depth_m=checks.depth(depth_m, self.max_depth_m),
            wait=wait,
            tolerance_m=tolerance_m,
            timeout_s=timeout_s,
            switch_mode=True,
        )
        await self._call("vehicle/cmd/hold_depth", req, timeout_s + 5.0)

    async def hold_altitude(
        self,
        altitude_m: float,
        wait: bool = True,
        tolerance_m: float = 0.1,
        timeout_s: float = 60.0,
    ) -> None:
        req = HoldAltitudeRequest(
            altitude_m=checks.altitude(altitude_m),
            wait=wait,
            tolerance_m=tolerance_m,
            timeout_s=timeout_s,
            switch_mode=True,
        )
        await self._call("vehicle/cmd/hold_altitude", req, timeout_s + 5.0)

    async def hold_heading(
        self,
        heading_rad: float,
        wait: bool = True,
        tolerance_rad: float = 0.05,
        timeout_s: float = 30.0,
    ) -> None:
        req = HoldHeadingRequest(
            heading_rad=checks.heading(heading_rad) % (2 * math.pi),
            wait=wait,
            tolerance_rad=tolerance_rad,
            timeout_s=timeout_s,
            switch_mode=True,
        )
        await self._call("vehicle/cmd/hold_heading", req, timeout_s + 5.0)

    async def move(
        self, x: int = 0, y: int = 0, z: int = 500, r: int = 0, duration_s: float = 1.0
    ) -> None:
        """MANUAL_CONTROL axes (x forward, y right, r yaw: -1000..1000; z 0..1000, 500
        neutral) for ``duration_s``; returns when done."""
        x, y, z, r, duration_s = checks.move(x, y, z, r, duration_s)
        req = MoveRequest(x=x, y=y, z=z, r=r, duration_s=duration_s)
        await self._call("vehicle/cmd/move", req, duration_s + 5.0)

    async def goto(
        self,
        north_m: float,
        east_m: float,
        tolerance_m: float = 0.25,
        hold: bool = True,
        timeout_s: float = 120.0,
    ) -> None:
        """Go to a local NED position (needs a DVL) and, with ``hold``, keep station there."""
        north_m, east_m = checks.north_east(north_m, east_m)
        req = GotoRequest(
            north_m=north_m,
            east_m=east_m,
            tolerance_m=tolerance_m,
            timeout_s=timeout_s,
            hold=hold,
        )
        await self._call("vehicle/cmd/goto", req, timeout_s + 5.0)

    async def release(
        self, depth: bool = False, heading: bool = False, motion: bool = True
    ) -> None:
        await self._call(
            "vehicle/cmd/release", ReleaseRequest(depth=depth, heading=heading, motion=motion)
        )

    async def land(
        self, down_thrust: float = 0.3, max_descent_m_s: float = 0.25, timeout_s: float = 60.0
    ) -> None:
        """Land (``vehicle/cmd/land``): descend until the seabed contact is seen, then hold
        the vehicle down; returns once the telemetry says ``landing == "landed"``.
        ``LandUnavailable`` when the vehicle service does not offer landing."""
        await self._land("land", "landed", timeout_s, down_thrust, max_descent_m_s)

    async def lift(self, timeout_s: float = 60.0) -> None:
        """Lift off the seabed; returns once the telemetry says ``landing == "hover"``."""
        await self._land("lift", "hover", timeout_s)

    async def _land(
        self,
        action: str,
        state: str,
        timeout_s: float,
        down_thrust: float = 0.3,
        max_descent_m_s: float = 0.25,
    ) -> None:
        key = _land_topic()
        if key is None:
            raise LandUnavailable(f"{LAND} is not in this stack's topics yet")
        request = messages.VehicleLand(  # type: ignore[attr-defined]
            action=action, down_thrust=down_thrust, max_descent_m_s=max_descent_m_s
        )
        try:
            await self.bus.arequest(key, request, timeout=wall_timeout(self.clock, 10.0))
        except CommandUnavailable:
            raise LandUnavailable(f"the vehicle service does not serve {LAND}") from None
        except CommandFailed as exc:
            raise MissionError(f"{LAND} ({action}): {exc.reason}") from None
        deadline = self.clock.now() + timeout_s
        while getattr(self.telemetry, "landing", None) != state:
            if self.clock.now() >= deadline:
                raise MissionError(
                    f"{LAND} ({action}): not {state} after {timeout_s:g} s "
                    f"(landing: {getattr(self.telemetry, 'landing', None)})"
                )
            await self.clock.sleep(0.1)

    # -- what the telemetry says ---------------------------------------------------------
    def link_up(self) -> bool:
        return self.telemetry is not None and self.telemetry.link == "connected"

    @property
    def has_dvl(self) -> bool:
        t = self.telemetry
        return bool(t and t.local_position_valid and t.position_ned_m is not None)

    def require(self) -> VehicleTelemetry:
        if self.telemetry is None:
            raise MissionError("no vehicle telemetry (is the vehicle service running?)")
        return self.telemetry


class ArmLink(_Link):
    """``rov.arm``: goto, trajectory, grip, stop, vent; ``state`` (manipulator/state)."""

    def __init__(self, bus: Any, clock: Any, geometry: Any = None) -> None:
        super().__init__(bus, clock)
        self.geometry = geometry
        self._state: ArmState | None = None

    @property
    def state(self) -> ArmState | None:
        return self._state

    @state.setter
    def state(self, msg: ArmState | None) -> None:
        self._state, self.heard_at = msg, time.monotonic()

    async def goto(self, point_m: Any, speed_m_s: float = 0.0, timeout_s: float = 30.0) -> None:
        """Move the tip to a point in arm_mount (m); returns on arrival."""
        p = checks.arm_point(point_m, self.geometry)
        req = ArmGoto(point_m=list(p), speed_m_s=speed_m_s, wait=True)
        await self._call("manipulator/cmd/goto", req, timeout_s)

    async def trajectory(
        self,
        kind: str,
        points_m: list[Any],
        speed_m_s: float,
        timeout_s: float = 60.0,
        **options: Any,
    ) -> None:
        kind, pts, speed = checks.trajectory(kind, points_m, speed_m_s, self.geometry)
        req = ArmTrajectory(kind=kind, points_m=pts, speed_m_s=speed, wait=True, **options)  # type: ignore[arg-type]
        await self._call("manipulator/cmd/trajectory", req, timeout_s)

    async def grip(self, action: str, timeout_s: float = 15.0) -> None:
        req = ArmGripper(action=checks.grip(action), wait=True)  # type: ignore[arg-type]
        await self._call("manipulator/cmd/gripper", req, timeout_s)

    async def open(self) -> None:
        await self.grip("open")

    async def close(self) -> None:
        await self.grip("close")

    async def stop(self, reason: str = "") -> None:
        await self._call("manipulator/cmd/stop", ArmStop(reason=reason))

    async def vent(self, reason: str = "") -> None:
        await self._call("manipulator/cmd/vent", ArmVent(reason=reason))

    def link_up(self) -> bool:
        return self.state is not None and self.state.link == "connected"

    @property
    def fault(self) -> str:
        """Why the manipulator cannot work now ("" when it can): no state, or its driver
        link down. (``state.faults`` are the manipulator's own reports of a motion that went
        wrong; the motion's command fails with them.)"""
        s = self.state
        if s is None:
            return "no manipulator state (is the manipulator service running?)"
        if s.link != "connected":
            return f"driver link {s.link}"
        return ""
