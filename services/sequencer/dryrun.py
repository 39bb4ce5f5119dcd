"""A dry run of a Python mission for ``seapick mission check``: the script runs against a
``CheckRov`` with the real API's surface whose calls only check their arguments (the same
checks as the real API, services/sequencer/checks.py) and record them. ``rov.vehicle`` and
``rov.arm`` are the real links (links.py) recording each command instead of sending it. Nothing
moves and no time passes; ``search`` yields one made-up target of each wanted species.

The first call that would fail becomes an ``Issue`` at the script's line that made it.
"""

from __future__ import annotations

import asyncio
import contextlib
import warnings
from typing import Any

from services.sequencer import checks
from services.sequencer.checks import MissionError
from services.sequencer.guard import guarded
from services.sequencer.links import ArmLink, VehicleLink
from services.sequencer.loader import Mission, _line_in
from services.sequencer.odometry import Basket
from services.sequencer.plan import Issue, Limits
from services.sequencer.rov import Rov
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


class CheckVehicle(VehicleLink):
    """``rov.vehicle`` of the dry run: the real link's calls and checks, each command recorded
    instead of sent, over the telemetry of a connected vehicle with a DVL."""

    def __init__(self, record: _Recorder, limits: Limits) -> None:
        super().__init__(None, None, limits.max_depth_m)
        self._r = record
        self.telemetry = VehicleTelemetry(
            link="connected",
            depth_m=0.0,
            altitude_m=10.0,
            altitude_valid=True,
            local_position_valid=True,
            position_ned_m=(0.0, 0.0, 0.0),
            heading_rad=0.0,
        )

    async def _call(self, key: str, request: Any, sim_timeout_s: float = 5.0) -> None:
        self._r(key)

    async def _land(self, action: str, state: str, timeout_s: float, *args: float) -> None:
        self._r("vehicle/cmd/land")


class CheckArm(ArmLink):
    """``rov.arm`` of the dry run: the real link's calls and checks, each command recorded
    instead of sent; the arm counts as connected (its ``state`` stays None)."""

    fault = ""

    def __init__(self, record: _Recorder) -> None:
        super().__init__(None, None)
        self._r = record

    def link_up(self) -> bool:
        return True

    async def _call(self, key: str, request: Any, sim_timeout_s: float = 5.0) -> None:
        self._r(key)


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
        self._t += checks.wait(seconds)
        self._r("wait")

    async def until(
        self, condition, timeout_s: float, poll_s: float = 0.1, wall_min_s: float = 1.0
    ) -> bool:
        checks.timeout(timeout_s)
        self._r("until")
        return bool(condition())

    # the same arguments and check as rov.vehicle's (Rov's also falls back to a depth hold)
    hold_altitude = property(lambda self: self.vehicle.hold_altitude)
    seabed_depth_m = property(lambda self: 10.0)

    async def park_arm(self) -> None:
        self._r("park_arm")

    def timeout(self, seconds: float):
        checks.timeout(seconds)
        return contextlib.AsyncExitStack()

    def note(self, text: str) -> None:
        self._r("note")

    # Rov's own: they only build an Area or call the steps below
    patch = Rov.patch
    collect = Rov.collect

    async def dive(
        self,
        to_altitude: float | None = None,
        to_depth: float | None = None,
        timeout_s: float | None = None,
    ) -> None:
        checks.dive_target(to_altitude, to_depth, self._limits.max_depth_m)
        self._r("dive")

    async def search(
        self,
        area: Area | None = None,
        pattern: str = "lawnmower",
        species: Any = SPECIES,
        altitude_m: float | None = None,
        spacing_m: float | None = None,
    ):
        _, _, wanted, _ = checks.search(area, pattern, species, altitude_m)
        self._r("search")
        for name in sorted(wanted):
            target = Target(self._next_id, name, (0.0, 0.0))
            self._next_id += 1
            target.status = "active"
            yield target

    async def pick(self, target: Target, retries: int | None = None) -> bool:
        checks.target(target)
        checks.retries(retries, 0)
        if self.holding is not None:
            raise MissionError(f"the gripper holds #{self.holding.id}: place it first")
        if self.basket.full:
            raise MissionError(f"the basket is full ({self.basket.count} animals)")
        target.status = "picked"
        self.holding = target
        self._r("pick")
        return True

    async def place(self, where: str = "basket") -> bool:
        checks.place(where)
        if self.holding is None:
            raise MissionError("place: the gripper holds nothing")
        self.basket.add(self.holding.species)
        self.holding = None
        self._r("place")
        return True

    async def surface(self) -> None:
        self._r("surface")


async def dry_run(mission: Mission, limits: Limits, timeout_s: float = 10.0) -> list[Issue]:
    """Every problem the script meets on its way through the dry run: a refused step is noted
    and the script goes on (guard.py); an error of the script's own stops it, noted at its
    line. Issues flagged structural (a name, an argument) are ones the static pass sees too."""
    return [issue for issue, _ in await dry_run_notes(mission, limits, timeout_s)]


async def dry_run_notes(
    mission: Mission, limits: Limits, timeout_s: float = 10.0
) -> list[tuple[Issue, bool]]:
    """``dry_run``'s issues, each with its structural flag."""
    rov, notes = guarded(CheckRov(limits), mission_parameter(mission), mission.path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a step not awaited: lint.py says so
        try:
            await asyncio.wait_for(mission.run(rov), timeout_s)
        except DryRunLimit:
            pass  # it ran this far; the rest depends on the water
        except TimeoutError:
            pass  # waits on something only the real stack provides
        except MissionError as exc:
            notes.add(str(exc), False, _line_in(exc, mission.path))
        except Exception as exc:
            notes.add(describe(exc), True, _line_in(exc, mission.path))
    return notes.found


def mission_parameter(mission: Mission) -> str:
    """The name the script gives ``rov`` (for messages)."""
    code = getattr(mission.run, "__code__", None)
    return code.co_varnames[0] if code is not None and code.co_argcount else "rov"


def describe(exc: Exception) -> str:
    """An error of the script's own: its type and message."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
