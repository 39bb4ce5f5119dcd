"""The picker: one target's pick, state by state (approach.py, reach.py, close.py,
verify.py, place.py), each state entered through ``Picker.step`` (the mission's state machine
guards it, services/sequencer/machine.py).

Per try: re-find the target in fresh top-camera frames (the arm parked over the basket, out of
the camera's way), plan the grasp from the new position, reach, close, carry over the basket
and have perception judge the grasp. A target not re-found where it was is *lost*: ``pick``
returns False and the search yields it again when it is seen.
"""

from __future__ import annotations

import contextlib
import math
from typing import TYPE_CHECKING

import numpy as np

from services.sequencer.checks import MissionError
from services.sequencer.pick import approach, close, reach, verify
from services.sequencer.pick.place import place
from services.sequencer.pick.servo import servo
from services.sequencer.pick.sight import Seen, reacquire
from services.sequencer.picking import GraspPlan, horizontal_offset_m, plan_grasp
from services.sequencer.runtime import Aborted
from services.sequencer.tracker import DONE, Target
from shared.frames import DEFAULT_MOUNTS, body_to_arm

if TYPE_CHECKING:
    from services.sequencer.rov import Rov


class Picker:
    def __init__(self, rov: Rov) -> None:
        self.rov = rov
        self.current: Target | None = None
        self.reachable = False
        self.last_look = ""
        self.arm_busy = False
        self.landed = False  # the vehicle landed to pick (approach.py)
        self.no_landing = False  # the vehicle service does not offer landing
        self.no_servo = False  # perception does not offer visual servoing
        self.correct_s = rov.settings.correct_s  # a last correction's duration, as measured
        self.basket_arm_m = tuple(float(v) for v in body_to_arm(np.asarray(rov.settings.basket_m)))
        self._camera_m = np.asarray(DEFAULT_MOUNTS.camera_top_m)
        self._rangefinder_z = DEFAULT_MOUNTS.rangefinder_m[2]

    def step(self, state: str, detail: str, target_id: int | None) -> None:
        """Enter a mission state: the one way the picker changes state (machine.transition
        guards it and refuses with the reason)."""
        self.rov.runtime.enter(state, detail, target_id)

    # -- what perception sees of the vehicle itself --------------------------------------
    def basket_on_seabed_body(self) -> np.ndarray | None:
        """Where the basket's contents appear on the seabed plane (base_link xy)."""
        alt = self.rov.altitude_m
        if alt is None:
            return None
        b = np.asarray(self.rov.settings.basket_m, float)
        c = self._camera_m
        if b[2] <= c[2]:
            return b[:2]
        k = (self._rangefinder_z + alt - c[2]) / (b[2] - c[2])
        return (c + (b - c) * k)[:2]

    def ignore(self, point_body_m: tuple[float, float, float]) -> bool:
        """True for detections that are the vehicle's own cargo, or while the arm is out
        reaching or carrying (what it holds would be tracked as a new animal)."""
        if self.arm_busy:
            return True
        spot = self.basket_on_seabed_body()
        if spot is None:
            return False
        limit = self.rov.settings.basket_ignore_m
        return math.hypot(point_body_m[0] - spot[0], point_body_m[1] - spot[1]) < limit

    # -- the arm -------------------------------------------------------------------------
    async def park(self) -> None:
        """The arm over the basket: out of the top camera's view of the target."""
        await self.rov.arm.goto(self.basket_arm_m, self.rov.settings.arm_travel_speed_m_s)

    def settled_ns(self) -> int:
        """Frames stamped after this show the arm where it now is."""
        return self.rov.clock.now_ns() + int(self.rov.settings.arm_settle_s * 1e9)

    async def learn_empty_gripper(self) -> None:
        await verify.learn_empty_gripper(self)

    async def place(self) -> bool:
        return await place(self)

    # -- pick ------------------------------------------------------------------------------
    async def pick(self, target: Target, tries: int) -> bool:
        rov = self.rov
        if target.status in DONE:
            raise MissionError(f"target #{target.id} is already {target.status}")
        if rov.holding is not None:
            raise MissionError(f"the gripper holds #{rov.holding.id}: place it first")
        if rov.basket.full:
            raise MissionError(f"the basket is full ({rov.basket.count} animals)")
        self.current = target
        target.status = "active"
        try:
            return await self._pick(target, tries)
        except Aborted:
            raise
        except MissionError as exc:  # one target's trouble (a refused move, a timeout)
            target.errors += 1
            target.status = "new" if target.errors < rov.settings.max_errors else "failed"
            rov.runtime.event(
                "error", detail=f"pick #{target.id} failed: {exc}", target_id=target.id
            )
            # the vehicle's sensors or a link dropped out (a stalled process): wait for them
            await rov.until(rov.sensors_ok, 30.0, wall_min_s=2.0)
            with contextlib.suppress(MissionError):
                await rov.arm.grip("open")
                await self.park()
            return False
        finally:
            self.current, self.reachable = None, False
            with contextlib.suppress(MissionError):
                await approach.lift(self)  # the search (or place) goes on hovering

    async def _pick(self, target: Target, tries: int) -> bool:
        rt, s = self.rov.runtime, self.rov.settings
        moves = aims = 0
        await approach.approach(self, target)
        await approach.settle(self, target)
        while target.attempts < tries:
            seen = await reacquire(self, target, s.reacquire_radius_m, first=target.attempts == 0)
            if seen is None:
                return self._lost(target)
            target.position_ned_m = seen.spot_ne
            arm_point = reach.arm_point_now(self, seen)
            plan: GraspPlan | None = None
            near = horizontal_offset_m(arm_point) <= s.reach_radius_m
            if near or moves >= s.max_repositions:
                try:
                    plan = plan_grasp(arm_point, target.species, seen.size_m)
                except MissionError as exc:
                    if moves >= s.max_repositions:
                        rt.event("error", detail=f"#{target.id}: {exc}", target_id=target.id)
                        break
            if plan is None:
                moves += 1
                rt.note(
                    f"#{target.id} is {horizontal_offset_m(arm_point):.2f} m off the arm: moving"
                )
                await approach.approach(self, target, arm_point)
                await approach.settle(self, target)
                continue
            self.reachable = True
            try:
                if await self._grasp(target, seen, tries):
                    return True
            except reach.AimLost as exc:  # the vehicle wandered off (or its DVL fix jumped)
                aims += 1
                rt.event("error", detail=f"#{target.id}: {exc}: looking again", target_id=target.id)
                await self.park()
                if aims > s.max_aims:
                    return self._lost(target)  # offered again when the search sees it
                await approach.approach(self, target)
                await approach.settle(self, target)
        target.status = "failed"
        rt.event(
            "pick_result",
            ok=False,
            species=target.species,
            target_id=target.id,
            attempt=target.attempts,
            detail=f"gave up #{target.id} after {target.attempts} tries",
        )
        await self.park()
        return False

    def _lost(self, target: Target) -> bool:
        rt = self.rov.runtime
        target.lost += 1
        target.status = "lost" if target.lost < self.rov.settings.max_lost else "failed"
        rt.record.counts.lost += 1
        rt.event(
            "target_lost",
            species=target.species,
            target_id=target.id,
            detail=f"#{target.id} not seen again near where it was ({self.last_look}): "
            "back to search",
        )
        return False

    async def _grasp(self, target: Target, seen: Seen, tries: int) -> bool:
        k = target.attempts + 1
        self.step("pick", f"{target.species} #{target.id}: try {k} of {tries}", target.id)
        self.arm_busy = True
        try:
            # the closed, empty gripper as seen here and now (the seabed behind the basket)
            await verify.learn_empty_gripper(self)
            plan = await reach.reach(self, target, seen, servo)
            await close.close(self, target, seen, plan, k)
            taken = await verify.verify(self, target, seen, plan, k)
        finally:
            self.arm_busy = False
        if taken:
            target.status = "picked"
            self.rov.holding = target
            self.rov.runtime.record.counts.picked += 1
            self._forget_doubles(target)
            return True
        # what was held (a grasp the checks missed) is in the basket now, and the basket behind
        # the empty gripper looks different
        await verify.learn_empty_gripper(self)
        self.step("settle", f"retry #{target.id}", target.id)
        return False

    def _forget_doubles(self, target: Target) -> None:
        """Other tracks next to a picked animal were probably it, placed a little off from
        higher up: they wait (lost) until they are seen again, which a real neighbour will be."""
        limit = self.rov.settings.double_m
        for t in self.rov.tracker.tracks:
            if (
                t is not target
                and t.status == "new"
                and t.distance_to(*target.position_ned_m) < limit
            ):
                t.status = "lost"
