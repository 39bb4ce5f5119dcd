"""Flying a search pattern and yielding targets as perception finds them (``rov.search``).

With a DVL each lane end is a ``goto``; without one each lane is a timed leg (hold the
heading, surge for distance / speed) and the position is dead-reckoned, which the mission
announces. A target that appears interrupts the lane: the search yields it, and when the
mission asks for the next one it flies back to where it left the lane and goes on.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator
from typing import TYPE_CHECKING

import numpy as np

from services.sequencer.checks import MissionError
from services.sequencer.runtime import Aborted
from services.sequencer.search import Area, lawnmower, path_length_m, swath_m, timed_legs
from services.sequencer.tracker import Target

if TYPE_CHECKING:
    from services.sequencer.rov import Rov

AREA_MARGIN_M = 0.5  # targets this far outside the area still count (the swath's edge)
GOTO_TRIES = 5
LEG_RETRIES = 2  # a leg that fails this many more times is skipped


class Searcher:
    def __init__(self, rov: Rov) -> None:
        self.rov = rov

    def lane_spacing_m(self, altitude_m: float) -> float:
        s = self.rov.settings
        if s.lane_spacing_m > 0:
            return s.lane_spacing_m
        cal = self.rov.calibration
        if cal is not None and cal.K[0] > 0:
            hfov = 2 * math.atan(cal.width / 2 / cal.K[0])
        else:
            hfov = math.radians(s.camera_hfov_deg)
        return max(swath_m(altitude_m, hfov) * (1 - s.lane_overlap), 0.2)

    async def run(
        self,
        area: Area,
        pattern: str,
        species: frozenset[str],
        altitude_m: float | None,
        spacing_m: float | None,
    ) -> AsyncIterator[Target]:
        rov, rt = self.rov, self.rov.runtime
        alt = altitude_m if altitude_m is not None else rov.settings.search_altitude_m
        spacing = spacing_m or self.lane_spacing_m(alt)
        waypoints = lawnmower(area, spacing, rov.position_ne())
        dvl = rov.vehicle.has_dvl
        rov.navigation = "dvl" if dvl else "timed"
        if dvl:
            rt.event(
                "navigation",
                detail=f"{pattern}: {len(waypoints) // 2} lanes {spacing:.2f} m "
                f"apart, {path_length_m(waypoints):.0f} m, DVL local position",
            )
        else:
            rt.event(
                "navigation",
                detail=f"{pattern}: no DVL local position: timed legs at "
                f"{rov.settings.search_speed_m_s:.2f} m/s, position dead-reckoned",
            )
        if rov.arm.fault == "":  # the arm waits over the basket, out of the camera's view
            await rt.step("park the arm", rov.park_arm, rov.settings.step_timeout_s)
        leg, rejoin, failures = 0, None, 0
        while True:
            target = self._next_ready(area, species)
            if target is None:
                if leg >= len(waypoints):
                    return
                try:
                    target = await rt.step(
                        f"search leg {leg + 1}/{len(waypoints)}",
                        lambda leg=leg, rejoin=rejoin: self._fly(
                            waypoints, leg, rejoin, alt, area, species
                        ),
                        rov.settings.step_timeout_s,
                    )
                except Aborted:
                    raise
                except MissionError as exc:  # a refused command on one leg: try it again
                    failures += 1
                    rt.event("error", detail=f"search leg {leg + 1}: {exc}")
                    if failures > LEG_RETRIES:
                        leg, rejoin, failures = leg + 1, None, 0
                    # the vehicle's sensors dropped out (a stalled autopilot): wait for them
                    await rov.until(rov.sensors_ok, 30.0, wall_min_s=3.0 * failures)
                    continue
                failures = 0
                if target is None:
                    leg, rejoin = leg + 1, None
                    continue
                rejoin = rov.position_ne()
            target.status = "active"
            yield target
            if target.status == "active":  # the script let it go
                target.status = "skipped"

    def _next_ready(self, area: Area, species: frozenset[str]) -> Target | None:
        rov = self.rov
        if rov.basket.full:
            return None
        ready = [
            t
            for t in rov.tracker.ready(species)
            if area.contains(*t.position_ned_m, margin_m=AREA_MARGIN_M)
        ]
        if not ready:
            return None
        here = rov.position_ne()
        return min(ready, key=lambda t: t.distance_to(*here))

    async def _fly(
        self, waypoints, leg: int, rejoin, alt: float, area: Area, species: frozenset[str]
    ) -> Target | None:
        """Fly towards waypoint ``leg`` (via ``rejoin``); a ready target ends it early."""
        rov = self.rov
        rov.runtime.enter("search", f"leg {leg + 1} of {len(waypoints)}")
        if rov.altitude_m is None or abs(rov.altitude_m - alt) > 0.1:
            await rov.hold_altitude(alt, wait=True, tolerance_m=0.1)
        else:
            await rov.hold_altitude(alt, wait=False)
        flight = asyncio.ensure_future(self._legs(waypoints, leg, rejoin))
        try:
            while not flight.done():
                target = self._next_ready(area, species)
                if target is not None:
                    return target
                # polled on the clock (sim time in simulation): a lockstep dive sees the same
                # target at the same tick whatever the machine
                tick = asyncio.ensure_future(rov.clock.sleep(0.05))
                await asyncio.wait({flight, tick}, return_when=asyncio.FIRST_COMPLETED)
                tick.cancel()
            flight.result()
            return self._next_ready(area, species)
        finally:
            if not flight.done():
                flight.cancel()

    async def _legs(self, waypoints, leg: int, rejoin) -> None:
        goal = (float(waypoints[leg][0]), float(waypoints[leg][1]))
        points = [rejoin, goal] if rejoin is not None else [goal]
        for point in points:
            await self._go(point)

    async def _go(self, point: tuple[float, float]) -> None:
        """One waypoint: a goto with the DVL (retried when its fix drops out for a moment),
        else a timed leg."""
        rov = self.rov
        for attempt in range(GOTO_TRIES):
            if not rov.vehicle.has_dvl and not await rov.until(
                lambda: rov.vehicle.has_dvl, 5.0, wall_min_s=3.0
            ):
                rov.navigation = "timed"
                rov.runtime.event(
                    "navigation", detail="no DVL local position: timed leg, position dead-reckoned"
                )
                await self._timed(point)
                return
            try:
                await rov.vehicle.goto(
                    point[0],
                    point[1],
                    tolerance_m=0.3,
                    hold=True,
                    timeout_s=rov.settings.step_timeout_s,
                )
                return
            except MissionError as exc:
                if attempt == GOTO_TRIES - 1:
                    raise
                rov.runtime.event("navigation", detail=f"goto interrupted ({exc}); trying again")
                await rov.clock.sleep(1.0)
                await rov.until(rov.sensors_ok, 10.0, wall_min_s=1.0 + attempt)

    async def _timed(self, point: tuple[float, float]) -> None:
        rov = self.rov
        s = rov.settings
        start = rov.position_ne()
        legs = timed_legs(np.array([start, point]), s.search_speed_m_s)
        for leg in legs:
            await rov.vehicle.hold_heading(leg.heading_rad, wait=True)
            t0 = rov.clock.now()
            try:
                await rov.vehicle.move(x=s.search_surge, duration_s=leg.duration_s)
            finally:
                done = min(rov.clock.now() - t0, leg.duration_s)
                rov.odometry.dead_reckon(leg.heading_rad, done * s.search_speed_m_s)
