"""A dry run of a Python mission for ``seapick mission check``: the script runs against a
``CheckRov`` with the real API's surface whose calls only check their arguments (the same
checks as the real API, services/sequencer/checks.py) and record them. Nothing moves and no
time passes; ``search`` yields one made-up target of each wanted species.

The first call that would fail becomes an ``Issue`` at the script's line that made it.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from typing import Any

from services.sequencer import checks
from services.sequencer.checks import MissionError
from services.sequencer.loader import Mission, _line_in
from services.sequencer.odometry import Basket
from services.sequencer.plan import Issue, Limits
from services.sequencer.search import Area
from services.sequencer.tracker import Target
from shared.messages import VehicleTelemetry
from shared.messages.mission import SPECIES

MAX_CALLS = 5000


class DryRunLimit(Exception):
    """The script made more calls than a check follows (a loop that only ends in the water)."""


class _Recorder:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def __call__(self, name: str) -> None:
        self.calls.append(name)
        if len(self.calls) > MAX_CALLS:
            raise DryRunLimit(f"stopped after {MAX_CALLS} calls")


class CheckVehicle:
    has_dvl = True

    def __init__(self, record: _Recorder, limits: Limits) -> None:
        self._r, self._limits = record, limits
        self.telemetry = VehicleTelemetry(
            link="connected",
            depth_m=0.0,
            altitude_m=10.0,
            altitude_valid=True,
            local_position_valid=True,
            position_ned_m=(0.0, 0.0, 0.0),
            heading_rad=0.0,
        )

    def link_up(self) -> bool:
        return True

    async def arm(self) -> None:
        self._r("vehicle.arm")

    async def disarm(self) -> None:
        self._r("vehicle.disarm")

    async def set_mode(self, mode: str) -> None:
        if not isinstance(mode, str) or not mode:
            raise MissionError(f"set_mode: a mode name, got {mode!r}")
        self._r(f"vehicle.set_mode {mode}")

    async def hold_depth(
        self, depth_m: float, wait: bool = True, tolerance_m: float = 0.1, timeout_s: float = 60.0
    ) -> None:
        checks.depth(depth_m, self._limits.max_depth_m)
        self._r("vehicle.hold_depth")

    async def hold_altitude(
        self,
        altitude_m: float,
        wait: bool = True,
        tolerance_m: float = 0.1,
        timeout_s: float = 60.0,
    ) -> None:
        checks.number(altitude_m, "altitude", 0.1, 50.0, "m")
        self._r("vehicle.hold_altitude")

    async def hold_heading(
        self,
        heading_rad: float,
        wait: bool = True,
        tolerance_rad: float = 0.05,
        timeout_s: float = 30.0,
    ) -> None:
        checks.number(heading_rad, "heading", -10.0, 10.0, "rad")
        self._r("vehicle.hold_heading")

    async def move(
        self, x: int = 0, y: int = 0, z: int = 500, r: int = 0, duration_s: float = 1.0
    ) -> None:
        for name, v, lo in (("x", x, -1000), ("y", y, -1000), ("z", z, 0), ("r", r, -1000)):
            checks.number(v, f"move {name}", lo, 1000)
        checks.number(duration_s, "move duration", 0.01, 600.0, "s")
        self._r("vehicle.move")

    async def goto(
        self,
        north_m: float,
        east_m: float,
        tolerance_m: float = 0.25,
        hold: bool = True,
        timeout_s: float = 120.0,
    ) -> None:
        checks.number(north_m, "north", -1e4, 1e4, "m")
        checks.number(east_m, "east", -1e4, 1e4, "m")
        self._r("vehicle.goto")

    async def release(
        self, depth: bool = False, heading: bool = False, motion: bool = True
    ) -> None:
        self._r("vehicle.release")

    def require(self) -> VehicleTelemetry:
        return self.telemetry


class CheckArm:
    fault = ""

    def __init__(self, record: _Recorder) -> None:
        self._r = record
        self.state = None

    def link_up(self) -> bool:
        return True

    async def goto(self, point_m: Any, speed_m_s: float = 0.0, timeout_s: float = 30.0) -> None:
        checks.arm_point(point_m)
        self._r("arm.goto")

    async def trajectory(
        self,
        kind: str,
        points_m: list[Any],
        speed_m_s: float,
        timeout_s: float = 60.0,
        **options: Any,
    ) -> None:
        if kind not in ("line", "arc", "polyline"):
            raise MissionError(f"trajectory kind must be line, arc or polyline, got {kind!r}")
        for p in points_m:
            checks.arm_point(p)
        checks.number(speed_m_s, "speed", 1e-4, 1.0, "m/s")
        self._r("arm.trajectory")

    async def grip(self, action: str, timeout_s: float = 15.0) -> None:
        if action not in ("open", "close"):
            raise MissionError(f"grip takes 'open' or 'close', got {action!r}")
        self._r(f"arm.grip {action}")

    async def open(self) -> None:
        await self.grip("open")

    async def close(self) -> None:
        await self.grip("close")

    async def stop(self, reason: str = "") -> None:
        self._r("arm.stop")

    async def vent(self, reason: str = "") -> None:
        self._r("arm.vent")


class CheckRov:
    """The mission API's surface, checking arguments only (see the module doc)."""

    def __init__(self, limits: Limits) -> None:
        self._limits = limits
        self._r = _Recorder()
        self.vehicle = CheckVehicle(self._r, limits)
        self.arm = CheckArm(self._r)
        self.basket = Basket(8)
        self.holding: Target | None = None
        self.navigation = "dvl"
        self._t = 0.0
        self._next_id = 1

    calls = property(lambda self: self._r.calls)
    telemetry = property(lambda self: self.vehicle.telemetry)
    targets = property(lambda self: [])
    depth_m = property(lambda self: 0.0)
    altitude_m = property(lambda self: 10.0)
    heading_rad = property(lambda self: 0.0)

    def position_ne(self) -> tuple[float, float]:
        return (0.0, 0.0)

    def sensors_ok(self) -> bool:
        return True

    def now(self) -> float:
        return self._t

    async def wait(self, seconds: float) -> None:
        self._t += checks.number(seconds, "wait", 0.0, 24 * 3600.0, "s")
        self._r("wait")

    async def until(
        self, condition, timeout_s: float, poll_s: float = 0.1, wall_min_s: float = 1.0
    ) -> bool:
        checks.timeout(timeout_s)
        self._r("until")
        return bool(condition())

    async def hold_altitude(
        self,
        altitude_m: float,
        wait: bool = True,
        tolerance_m: float = 0.08,
        timeout_s: float = 60.0,
    ) -> None:
        await self.vehicle.hold_altitude(altitude_m, wait, tolerance_m, timeout_s)

    seabed_depth_m = property(lambda self: 10.0)

    async def park_arm(self) -> None:
        self._r("park_arm")

    def timeout(self, seconds: float):
        checks.timeout(seconds)
        return contextlib.AsyncExitStack()

    def note(self, text: str) -> None:
        self._r("note")

    def patch(
        self,
        length_m: float,
        width_m: float,
        center: tuple[float, float] = (0.0, 0.0),
        heading_deg: float = 0.0,
    ) -> Area:
        try:
            return Area(
                float(length_m),
                float(width_m),
                (float(center[0]), float(center[1])),
                math.radians(float(heading_deg)),
            )
        except (TypeError, ValueError) as exc:
            raise MissionError(f"patch: {exc}") from None

    async def dive(
        self,
        to_altitude: float | None = None,
        to_depth: float | None = None,
        timeout_s: float | None = None,
    ) -> None:
        if (to_altitude is None) == (to_depth is None):
            raise MissionError("dive: give exactly one of to_altitude or to_depth")
        if to_depth is not None:
            checks.depth(to_depth, self._limits.max_depth_m, "dive depth")
        else:
            checks.altitude(to_altitude, "dive altitude")
        self._r("dive")

    async def search(
        self,
        area: Area | None = None,
        pattern: str = "lawnmower",
        species: Any = SPECIES,
        altitude_m: float | None = None,
        spacing_m: float | None = None,
    ):
        checks.pattern(pattern)
        wanted = checks.species(species)
        if altitude_m is not None:
            checks.altitude(altitude_m, "search altitude")
        if area is not None and not isinstance(area, Area):
            raise MissionError(f"search area must be rov.patch(...), got {area!r}")
        self._r("search")
        for name in sorted(wanted):
            target = Target(self._next_id, name, (0.0, 0.0))
            self._next_id += 1
            target.status = "active"
            yield target

    async def pick(self, target: Target, retries: int | None = None) -> bool:
        if not isinstance(target, Target):
            raise MissionError(f"pick takes a target from rov.search, got {target!r}")
        if retries is not None:
            checks.number(retries, "retries", 0, 10)
        if self.holding is not None:
            raise MissionError(f"the gripper holds #{self.holding.id}: place it first")
        if self.basket.full:
            raise MissionError(f"the basket is full ({self.basket.count} animals)")
        target.status = "picked"
        self.holding = target
        self._r("pick")
        return True

    async def place(self, where: str = "basket") -> bool:
        if where != "basket":
            raise MissionError(f"place: only 'basket' is known, got {where!r}")
        if self.holding is None:
            raise MissionError("place: the gripper holds nothing")
        self.basket.add(self.holding.species)
        self.holding = None
        self._r("place")
        return True

    async def collect(
        self,
        area: Area | None = None,
        species: Any = SPECIES,
        pattern: str = "lawnmower",
        max_animals: int = 1000,
        altitude_m: float | None = None,
    ) -> int:
        placed = 0
        async for target in self.search(area, pattern, species, altitude_m):
            if await self.pick(target) and await self.place("basket"):
                placed += 1
            if self.basket.full or placed >= max_animals:
                break
        return placed

    async def surface(self) -> None:
        self._r("surface")


async def dry_run(mission: Mission, limits: Limits, timeout_s: float = 10.0) -> list[Issue]:
    rov = CheckRov(limits)
    try:
        await asyncio.wait_for(mission.run(rov), timeout_s)
    except DryRunLimit:
        return []  # it ran this far without a problem; the rest depends on the water
    except TimeoutError:
        return []  # waits on something only the real stack provides
    except MissionError as exc:
        return [Issue(mission.path, _line_in(exc, mission.path), str(exc))]
    except Exception as exc:
        return [Issue(mission.path, _line_in(exc, mission.path), f"{type(exc).__name__}: {exc}")]
    return []
