"""The mission API: ``rov``, what a mission script talks to (see docs/mission.md).

    async def mission(rov):
        await rov.dive(to_altitude=0.6)
        async for target in rov.search(area=rov.patch(10, 10), species={"urchin"}):
            if await rov.pick(target):
                await rov.place("basket")
            if rov.basket.full:
                break
        await rov.surface()

High-level steps (``dive``, ``search``, ``pick``, ``place``, ``surface``, ``collect``) are built
from the building blocks ``rov.vehicle`` and ``rov.arm`` (services/sequencer/links.py), the
telemetry (``rov.telemetry``, ``rov.arm.state``), the targets perception reports
(``rov.targets``) and time on the service clock (``rov.wait``, ``rov.timeout``). Every step
goes through the mission's state machine (services/sequencer/machine.py), so a step that is not
safe now is refused with the reason.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import AsyncIterator
from typing import Any

from services.sequencer import checks
from services.sequencer.checks import MissionError
from services.sequencer.links import ArmLink, VehicleLink
from services.sequencer.machine import Context
from services.sequencer.odometry import Basket, Odometry
from services.sequencer.pick.picker import Picker
from services.sequencer.runtime import MissionRuntime
from services.sequencer.seabed import Seabed
from services.sequencer.search import Area
from services.sequencer.searching import Searcher
from services.sequencer.settings import Settings
from services.sequencer.sightings import Sightings
from services.sequencer.stream import Stream
from services.sequencer.tracker import Target, Tracker
from shared.messages import ArmState, CameraCalibration, Targets, VehicleTelemetry
from shared.messages.mission import SPECIES, SearchedArea
from shared.topics import topic

SURFACE_DEPTH_M = 0.3
ASCEND_TRIES = 4


class Rov(Seabed, Sightings):
    """One vehicle, its arm, its cameras' targets and the mission's state, over the bus."""

    def __init__(
        self,
        bus: Any,
        clock: Any,
        settings: Settings | None = None,
        runtime: MissionRuntime | None = None,
    ) -> None:
        self.bus, self.clock = bus, clock
        self.settings = settings or Settings.defaults()
        self.vehicle = VehicleLink(bus, clock, self.settings.max_depth_m)
        self.arm = ArmLink(bus, clock)
        self.basket = Basket(self.settings.basket_capacity)
        self.tracker = Tracker(min_confidence=self.settings.min_confidence)
        self.odometry = Odometry()
        self.runtime = runtime or MissionRuntime(clock, self.context)
        self._frames, self._servo = Stream(clock), Stream(clock, maxlen=8)
        self.frames: deque[Targets] = self._frames.messages
        self.calibration: CameraCalibration | None = None
        self.holding: Target | None = None
        self.navigation = "unknown"
        self._searcher = Searcher(self)
        self._picker = Picker(self)
        s = self.settings
        bus.subscribe(topic("vehicle/telemetry"), self._on_telemetry)
        bus.subscribe(topic("manipulator/state"), self._on_arm_state, latest=True)
        bus.subscribe(topic("perception/targets"), self._on_targets)
        bus.subscribe(topic("perception/servo"), self._servo.append)
        bus.subscribe(topic("camera/{camera}/calibration"), self._on_calibration, camera=s.camera)

    # -- what the vehicle reports ----------------------------------------------------------
    @property
    def telemetry(self) -> VehicleTelemetry | None:
        return self.vehicle.telemetry

    @property
    def targets(self) -> list[Target]:
        """Every tracked target (see services/sequencer/tracker.py for the statuses)."""
        return list(self.tracker.tracks)

    @property
    def heading_rad(self) -> float:
        t = self.telemetry
        return float(t.heading_rad if t and t.heading_rad is not None else 0.0)

    def sensors_ok(self) -> bool:
        """The autopilot link up and its attitude, depth, altitude (or a remembered seabed) and,
        if the vehicle has one, DVL readings current: what a search leg needs."""
        t = self.telemetry
        return bool(
            t
            and t.link == "connected"
            and t.attitude_valid
            and t.depth_m is not None
            and self.altitude_m is not None
            and (self.vehicle.has_dvl or self.navigation != "dvl")
        )

    def position_ne(self) -> tuple[float, float]:
        """Local north/east: the DVL's, else the dead-reckoned estimate (timed legs)."""
        t = self.telemetry
        if self.vehicle.has_dvl and t is not None and t.position_ned_m is not None:
            return t.position_ned_m[0], t.position_ned_m[1]
        return self.odometry.dead_reckoned_ne

    def context(self) -> Context:
        """The snapshot the state machine's guards read."""
        t = self.telemetry
        failsafes = (
            tuple(t.failsafe) + (("leak",) if t.leak and "leak" not in t.failsafe else ())
            if t
            else ()
        )
        fault = self.arm.fault
        return Context(
            link=t.link if t else "waiting",
            armed=bool(t and t.armed),
            depth_m=t.depth_m if t else None,
            altitude_m=self.altitude_m,
            failsafes=failsafes,
            manipulator_ok=not fault,
            manipulator_fault=fault,
            has_target=self._picker.current is not None,
            target_reachable=self._picker.reachable,
            holding=self.holding is not None,
            max_depth_m=self.settings.max_depth_m,
            min_pick_altitude_m=0.15,
            max_pick_altitude_m=max(0.6, self.settings.pick_altitude_m + 0.15),
            depth_target_m=self._depth_target,
        )

    # -- subscriptions ---------------------------------------------------------------------
    def _on_telemetry(self, msg: VehicleTelemetry) -> None:
        self.vehicle.telemetry = msg
        self.odometry.on_telemetry(msg)
        self._remember_seabed(msg)

    def _on_arm_state(self, msg: ArmState) -> None:
        self.arm.state = msg

    def _on_calibration(self, msg: CameraCalibration) -> None:
        self.calibration = msg

    # -- time ------------------------------------------------------------------------------
    def now(self) -> float:
        return self.clock.now()

    async def wait(self, seconds: float) -> None:
        s = checks.wait(seconds)
        await self.runtime.step("wait", lambda: self.clock.sleep(s))

    async def until(
        self, condition, timeout_s: float, poll_s: float = 0.1, wall_min_s: float = 1.0
    ) -> bool:
        """Wait until ``condition()`` is true; False if not within ``timeout_s`` of service
        time (and at least ``wall_min_s`` of wall time: a busy machine stalls processes)."""
        deadline = self.clock.now() + checks.timeout(timeout_s)
        wall_deadline = self.clock.monotonic() + wall_min_s
        while not condition():
            if self.clock.now() >= deadline and self.clock.monotonic() >= wall_deadline:
                return False
            await self.clock.sleep(poll_s)
        return True

    def timeout(self, seconds: float):
        """``async with rov.timeout(30):`` — TimeoutError after 30 s of service time."""
        return self.runtime.timeout(checks.timeout(seconds))

    def note(self, text: str) -> None:
        """Put a note of the script's in the mission's events (kind ``info``)."""
        self.runtime.event("info", detail=str(text)[:500])

    # -- high-level steps ------------------------------------------------------------------
    def patch(
        self,
        length_m: float,
        width_m: float,
        center: tuple[float, float] = (0.0, 0.0),
        heading_deg: float = 0.0,
    ) -> Area:
        """A rectangle on the seabed (m), centred on ``center`` (NED; default: the dive start)."""
        return checks.area(length_m, width_m, center, heading_deg)

    def missing(self, manipulator: bool = True, perception: bool = True) -> str:
        """What the mission still waits for ("" when the stack is ready)."""
        t = self.telemetry
        if t is None or t.link != "connected":
            return "vehicle telemetry with a connected autopilot"
        if t.failsafe:  # ArduSub reports CRITICAL while it boots, too
            return f"vehicle without an active failsafe (now: {', '.join(t.failsafe)})"
        if manipulator and (self.arm.state is None or self.arm.state.link != "connected"):
            return "a manipulator connected to its driver"
        if perception and not self.frames:
            return "perception targets"
        return ""

    async def wait_ready(
        self, timeout_s: float, require_manipulator: bool = True, require_perception: bool = False
    ) -> None:
        """Wait for vehicle telemetry with a live autopilot link (and the manipulator's state,
        and perception's first frame). ``timeout_s`` is wall time: processes start in it."""

        async def ready() -> None:
            # polled on the clock (sim time: the mission starts at the same tick of every run
            # of a lockstep dive), bounded by the wall timeout below. Ready for ready_settle_s
            # on end: ArduSub flickers CRITICAL for its first ~3 s of uptime (its leak
            # detector counts a leak until 3 s after boot, with no STATUSTEXT for 20 s)
            since = None
            while True:
                now = self.clock.monotonic()
                if self.missing(require_manipulator, require_perception):
                    since = None
                elif since is None:
                    since = now
                if since is not None and now - since >= self.settings.ready_settle_s:
                    return
                await self.clock.sleep(0.1)

        try:
            await asyncio.wait_for(ready(), timeout_s)
        except TimeoutError:
            missing = self.missing(require_manipulator, require_perception)
            raise MissionError(
                f"the stack is not ready after {timeout_s:g} s: no {missing}"
            ) from None

    async def dive(
        self,
        to_altitude: float | None = None,
        to_depth: float | None = None,
        timeout_s: float | None = None,
    ) -> None:
        """Arm if needed and go down to a height above the seabed or to a depth; returns
        once there (holding depth and heading)."""
        target = checks.dive_target(to_altitude, to_depth, self.settings.max_depth_m)
        limit = timeout_s or self.settings.step_timeout_s

        async def run() -> None:
            if self.runtime.state == "idle":
                self.runtime.enter("prepare", "arming")
            t = self.vehicle.require()
            if not t.armed:
                await self._arm()
                if not await self.until(
                    lambda: bool(self.telemetry and self.telemetry.armed), 10.0
                ):
                    raise MissionError("the autopilot accepted arming but does not report armed")
            await self.vehicle.hold_heading(self.heading_rad, wait=False)
            if to_depth is not None:
                self._depth_target = target
                self.runtime.enter("descend", f"to {target:.1f} m depth")
                await self.vehicle.hold_depth(target, wait=True, timeout_s=limit)
            else:
                self.runtime.enter("descend", f"to {target:.2f} m above the seabed")
                await self._descend_to_altitude(target, limit)

        await self.runtime.step("dive", run, limit + 30.0)

    async def _arm(self) -> None:
        """Arm; a refusal (the autopilot's pre-arm checks, e.g. the firmware still booting)
        is asked again every second for ``arm_wait_s`` of service time."""
        deadline = self.clock.now() + self.settings.arm_wait_s
        while True:
            try:
                await self.vehicle.arm()
                return
            except MissionError as exc:
                if self.clock.now() >= deadline or not self.vehicle.link_up():
                    raise
                self.runtime.note(f"arming refused, asking again in 1 s: {exc}")
                await self.clock.sleep(1.0)

    def search(
        self,
        area: Area | None = None,
        pattern: str = "lawnmower",
        species: Any = SPECIES,
        altitude_m: float | None = None,
        spacing_m: float | None = None,
    ) -> AsyncIterator[Target]:
        """Fly a search pattern over ``area`` (default: 10 x 10 m around the dive start) and
        yield each new target of the wanted species; a target lost during a pick is yielded
        again when it is seen again."""
        area, pattern, wanted, altitude_m = checks.search(area, pattern, species, altitude_m)
        area = area or self.patch(10, 10)
        searched = SearchedArea(
            center_ned_m=area.center_ned_m,
            length_m=area.length_m,
            width_m=area.width_m,
            heading_rad=area.heading_rad,
        )
        if searched not in self.runtime.record.searched_areas:
            self.runtime.record.searched_areas.append(searched)
        return self._searcher.run(area, pattern, wanted, altitude_m, spacing_m)

    async def pick(self, target: Target, retries: int | None = None) -> bool:
        """Settle over ``target`` and grasp it, retrying a failed grasp; True if it is in the
        gripper. False when it was lost (the search will offer it again) or all tries failed."""
        checks.target(target)
        tries = 1 + checks.retries(retries, self.settings.retries)
        return await self.runtime.step(
            f"pick #{target.id}",
            lambda: self._picker.pick(target, tries),
            self.settings.step_timeout_s,
        )

    async def place(self, where: str = "basket") -> bool:
        """Put what the gripper holds into the basket."""
        checks.place(where)
        return await self.runtime.step("place", self._picker.place, self.settings.step_timeout_s)

    async def collect(
        self,
        area: Area | None = None,
        species: Any = SPECIES,
        pattern: str = "lawnmower",
        max_animals: int = 1000,
        altitude_m: float | None = None,
    ) -> int:
        """Search and pick until the area is covered, the basket full or ``max_animals``
        placed; returns how many were placed."""
        placed = 0
        async for target in self.search(area, pattern, species, altitude_m):
            if await self.pick(target) and await self.place("basket"):
                placed += 1
            if self.basket.full or placed >= max_animals:
                break
        return placed

    async def park_arm(self) -> None:
        """Move the arm over the basket, out of the top camera's view of the seabed (and learn
        how the closed, empty gripper looks there)."""
        await self._picker.learn_empty_gripper()

    async def surface(self) -> None:
        """Stow the arm and go up (ArduSub's SURFACE mode); disarm at the surface."""

        async def run() -> None:
            self.runtime.enter("surface", "ascending")
            await self.safe_arm(vent=self.holding is None)
            await self.ascend()

        await self.runtime.step("surface", run, self.settings.surface_timeout_s + 30.0)

    # -- safety (also used by the service on abort and failsafe) ---------------------------
    async def safe_arm(self, vent: bool) -> None:
        """Stop the arm, then vent it (the safe state) or keep holding."""
        for call in (self.arm.stop, self.arm.vent) if vent else (self.arm.stop,):
            # a dead manipulator is as safe as it gets; the vehicle still goes up
            with contextlib.suppress(MissionError):
                await call("mission safety")

    async def ascend(self) -> None:
        """Up in ArduSub's SURFACE mode (asked again while the autopilot does not answer;
        failing that, a depth target at the surface); disarm once up."""
        for attempt in range(ASCEND_TRIES):
            try:
                await self.vehicle.release(depth=True, heading=True, motion=True)
                await self.vehicle.set_mode("SURFACE")
                break
            except MissionError as exc:
                self.runtime.event("error", detail=f"surfacing: {exc}; trying again")
                if attempt == ASCEND_TRIES - 1:
                    await self.vehicle.hold_depth(0.0, wait=False)
                await self.until(lambda: self.vehicle.link_up(), 5.0, wall_min_s=2.0)

        async def up() -> None:
            while (self.depth_m or 0.0) > SURFACE_DEPTH_M:
                await self.clock.sleep(0.5)

        await self.runtime.with_timeout(up(), self.settings.surface_timeout_s, "ascent")
        t = self.telemetry
        if t is not None and t.armed:
            await self.vehicle.disarm()
            await self.until(lambda: not (self.telemetry and self.telemetry.armed), 10.0)

    async def hold_here(self) -> None:
        """Hold depth (and station with a DVL) where the vehicle is now."""
        await self.vehicle.release(motion=True)
        if self.depth_m is not None:
            await self.vehicle.hold_depth(max(self.depth_m, 0.0), wait=False)
        if self.vehicle.has_dvl:
            n, e = self.position_ne()
            asyncio.ensure_future(self._quiet(self.vehicle.goto(n, e, hold=True)))

    @staticmethod
    async def _quiet(awaitable: Any) -> None:
        with contextlib.suppress(MissionError, asyncio.CancelledError):
            await awaitable
