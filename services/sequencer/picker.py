"""Picking and placing (``rov.pick``, ``rov.place``), as in the paper's field procedure.

approach: put the target under the arm's axis (a DVL goto; without a DVL, a timed nudge);
settle: sink to just above the seabed and hold depth and heading (the vehicle service keeps
station); then, per try: re-find the target in fresh top-camera frames (the arm parked over
the basket, out of the camera's way), plan the grasp from the new position, open, reach over
it (re-aiming for the vehicle's drift), lower, close, lift and carry to the basket, and look
twice: between the gripper's fingers (unchanged from the empty gripper: nothing held), then,
the gripper opened over the basket (what it held falls in), at the spot (an animal still
there: the grasp failed, retry). A target not re-found where
it was is *lost*: ``pick`` returns False and the search yields it again when it is seen.
"""

from __future__ import annotations

import contextlib
import math
import statistics
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from services.sequencer.checks import MissionError
from services.sequencer.picking import GraspPlan, horizontal_offset_m, plan_grasp, vehicle_goal_ned
from services.sequencer.runtime import Aborted
from services.sequencer.tracker import DONE, Target
from shared.frames import DEFAULT_MOUNTS, body_to_arm, body_to_ned, ned_to_body
from shared.messages import Detection

if TYPE_CHECKING:
    from services.sequencer.rov import Rov

MAX_REPOSITIONS = 2
MAX_LOST = 2  # a target lost this many times is given up
MAX_ERRORS = 2  # ... and one whose pick failed this many times (a refused move, a timeout)
BASKET_IGNORE_M = 0.14  # detections this close to the basket's image on the seabed are its contents
TRAVEL_SPEED_M_S = 0.08  # the arm's moves between park, hover and lift
REACH_SPEED_M_S = 0.08  # the last few centimetres down onto the animal
CORRECT_SPEED_M_S = 0.1  # a last correction before closing
CORRECT_M = 0.002  # re-aim before closing if the target moved this much under the gripper
ARM_SETTLE_S = 0.6  # the camera's view of the arm lags its moves by a frame or two
# The view between the fingers (mean grey-level change from the closed, empty gripper, seen
# over the basket just before the grasp): measured in sim dives, held animals changed it by
# 8-90 (mostly > 20; a sea cucumber held by one end the least), an empty gripper by 1-4, and
# once by 19 (cause not found: the arm parked a little apart?).
# So the view alone decides only when the spot on the seabed is unclear; an animal still lying
# at the spot outweighs it unless the change is large (a neighbour lies there).
HELD_DIFFERENCE = 10.0
EMPTY_DIFFERENCE = 5.0
FULL_DIFFERENCE = 25.0
SEEN_AGAIN = 2  # frames with an animal at the spot after a grasp: it is still there (one can be
# perception's false positive on the sand)
MAX_AIMS = 4  # reaches abandoned because the target moved under the arm, per pick
DOUBLE_M = 0.4  # another track this close to a picked animal was likely the same animal
MAX_DRIFT_M = 0.12  # a target that moved more under the arm (bad DVL data?) is looked at again
# a loaded machine can leave perception a few frames behind: wait this long (sim) for one
FRAME_TIMEOUT_S = 6.0
# the DVL fix an aim is computed from must be this fresh (sim s): a stale one (a busy machine
# held the vehicle's messages back) puts the gripper where the vehicle was, not where it is
FRESH_POSITION_S = 0.35
# How far ahead (sim s) each aim looks: the reach's expected duration, then the time from the
# close command to the fingers shutting (measured in sim dives: 0.01-0.11 s). A correction's
# duration is measured as the picker goes (Picker.correct_s), starting from CORRECT_S.
REACH_S, CORRECT_S, CLOSE_S = 1.0, 0.3, 0.1
MAX_CORRECTIONS = 3  # re-aims before closing, each as late as it can be


def spot_verdict(there: int, empty: int) -> str:
    """What fresh frames say of the spot after a grasp (pure): ``there`` (an animal showed
    near it in ``SEEN_AGAIN`` frames), ``gone`` (none showed, in two frames at least) or
    ``unclear`` (too few frames)."""
    if there >= SEEN_AGAIN:
        return "there"
    return "gone" if empty >= 2 else "unclear"


def grasp_taken(gripper_difference: float | None, spot: str) -> bool:
    """Whether a closed grasp holds the animal, from the view between the fingers and the
    spot's verdict (pure)."""
    diff = gripper_difference
    if spot == "there":  # still lying there: held only if the gripper is clearly full
        return diff is not None and diff >= FULL_DIFFERENCE
    if spot == "gone":  # gone from the seabed: held unless the gripper looks empty
        return diff is None or diff > EMPTY_DIFFERENCE
    return diff is not None and diff >= HELD_DIFFERENCE


class AimLost(MissionError):
    """The target moved too far under the arm to trust the aim: settle and look again."""


@dataclass(frozen=True)
class Seen:
    """A target found again: its seabed point in arm_mount as seen, in ned (with a DVL: the
    median over the frames, each placed with the vehicle's pose when it was taken), its size
    and its spot on the seabed (ne)."""

    arm_m: np.ndarray
    ned_m: np.ndarray | None
    size_m: float | None
    spot_ne: tuple[float, float]


class Picker:
    def __init__(self, rov: Rov) -> None:
        self.rov = rov
        self.current: Target | None = None
        self.reachable = False
        self.last_look = ""
        self.arm_busy = False
        self.empty_gripper: np.ndarray | None = None  # the closed, empty gripper as seen
        self.correct_s = CORRECT_S  # how long a last correction takes, as measured (sim s)
        self.basket_arm_m = tuple(float(v) for v in body_to_arm(np.asarray(rov.settings.basket_m)))
        self._camera_m = np.asarray(DEFAULT_MOUNTS.camera_top_m)
        self._rangefinder_z = DEFAULT_MOUNTS.rangefinder_m[2]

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
        return math.hypot(point_body_m[0] - spot[0], point_body_m[1] - spot[1]) < BASKET_IGNORE_M

    def detection_ned(self, det: Detection) -> np.ndarray | None:
        """The seabed point under a detection in ned: perception's (placed with the vehicle's
        pose when the frame was taken) with a DVL, else from base_link and dead reckoning."""
        rov = self.rov
        if det.position_ned_m is not None and rov.vehicle.has_dvl:
            return np.asarray(det.position_ned_m, float)
        t = rov.telemetry
        if t is None or det.position_base_link_m is None:
            return None
        n, e = rov.position_ne()
        return body_to_ned(
            np.asarray(det.position_base_link_m),
            (n, e, t.depth_m or 0.0),
            t.roll_rad,
            t.pitch_rad,
            t.yaw_rad,
        )

    def detection_ne(self, det: Detection) -> tuple[float, float] | None:
        ned = self.detection_ned(det)
        return None if ned is None else (float(ned[0]), float(ned[1]))

    def arm_point_now(self, seen: Seen, ahead_s: float = 0.0) -> np.ndarray:
        """Where the target is in arm_mount ``ahead_s`` from now. With a DVL: its ned point
        seen from the vehicle's pose now (station keeping in a current wanders a few cm while
        the arm moves), the DVL's position carried on at its velocity over its age and
        ``ahead_s``. Without one: where it was seen."""
        rov = self.rov
        t = rov.telemetry
        if seen.ned_m is None or t is None or not rov.vehicle.has_dvl or t.position_ned_m is None:
            return seen.arm_m
        position = np.asarray(t.position_ned_m, float)
        if t.velocity_ned_m_s is not None:
            measured_s = t.stamp_ns / 1e9 - (t.local_position_age_s or 0.0)
            lead = min(max(rov.clock.now() - measured_s, 0.0), 0.5) + ahead_s
            position = position + np.asarray(t.velocity_ned_m_s, float) * lead
        return body_to_arm(ned_to_body(seen.ned_m, position, t.roll_rad, t.pitch_rad, t.yaw_rad))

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
            target.status = "new" if target.errors < MAX_ERRORS else "failed"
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

    async def _pick(self, target: Target, tries: int) -> bool:
        rt, s = self.rov.runtime, self.rov.settings
        moves = aims = 0
        await self._approach(target)
        await self._settle(target)
        while target.attempts < tries:
            seen = await self._reacquire(target, s.reacquire_radius_m, first=target.attempts == 0)
            if seen is None:
                return self._lost(target)
            target.position_ned_m = seen.spot_ne
            arm_point = self.arm_point_now(seen)
            plan: GraspPlan | None = None
            if horizontal_offset_m(arm_point) <= s.reach_radius_m or moves >= MAX_REPOSITIONS:
                try:
                    plan = plan_grasp(arm_point, target.species, seen.size_m)
                except MissionError as exc:
                    if moves >= MAX_REPOSITIONS:
                        rt.event("error", detail=f"#{target.id}: {exc}", target_id=target.id)
                        break
            if plan is None:
                moves += 1
                rt.note(
                    f"#{target.id} is {horizontal_offset_m(arm_point):.2f} m off the arm: moving"
                )
                await self._approach(target, arm_point)
                await self._settle(target)
                continue
            self.reachable = True
            try:
                if await self._grasp(target, seen, tries):
                    return True
            except AimLost as exc:  # the vehicle wandered off (or its DVL fix jumped)
                aims += 1
                rt.event("error", detail=f"#{target.id}: {exc}: looking again", target_id=target.id)
                await self.park()
                if aims > MAX_AIMS:
                    return self._lost(target)  # offered again when the search sees it
                await self._approach(target)
                await self._settle(target)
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
        target.status = "lost" if target.lost < MAX_LOST else "failed"
        rt.record.counts.lost += 1
        rt.event(
            "target_lost",
            species=target.species,
            target_id=target.id,
            detail=f"#{target.id} not seen again near where it was ({self.last_look}): "
            "back to search",
        )
        return False

    async def _approach(self, target: Target, arm_point: np.ndarray | None = None) -> None:
        rov, s = self.rov, self.rov.settings
        rov.runtime.enter("approach", f"to {target.species} #{target.id}", target.id)
        await self.park()
        mount = DEFAULT_MOUNTS.arm_mount_m
        if rov.vehicle.has_dvl:
            goal = vehicle_goal_ned(target.position_ned_m, rov.heading_rad, (mount[0], mount[1]))
            await rov.vehicle.goto(
                goal[0],
                goal[1],
                tolerance_m=s.goto_tolerance_m,
                hold=True,
                timeout_s=min(s.step_timeout_s, 120.0),
            )
            return
        # No DVL: nudge by the offset seen in the body frame, with timed surge/sway.
        if arm_point is None:
            return
        dx, dy = float(arm_point[0]), -float(arm_point[1])  # arm_mount -> body x, y
        for axis, dist in (("x", dx), ("y", dy)):
            if abs(dist) > 0.03:
                duration = abs(dist) / s.search_speed_m_s
                push = int(math.copysign(s.search_surge, dist))
                await rov.vehicle.move(**{axis: push}, duration_s=max(duration, 0.1))

    async def _settle(self, target: Target) -> None:
        rov, s = self.rov, self.rov.settings
        await rov.until(lambda: rov.altitude_m is not None, 5.0)  # a rangefinder dropout passes
        rov.runtime.enter("settle", f"{s.pick_altitude_m:.2f} m over #{target.id}", target.id)
        await rov.hold_altitude(s.pick_altitude_m, wait=True, tolerance_m=0.03, timeout_s=60.0)

    async def park(self) -> None:
        """The arm over the basket: out of the top camera's view of the target."""
        await self.rov.arm.goto(self.basket_arm_m, TRAVEL_SPEED_M_S)

    def settled_ns(self) -> int:
        """Frames stamped after this show the arm where it now is (the camera draws it a
        frame or two late)."""
        return self.rov.clock.now_ns() + int(ARM_SETTLE_S * 1e9)

    async def look_at_gripper(self, frames: int = 2) -> np.ndarray | None:
        """What the top camera sees between the gripper's fingers (median of fresh frames)."""
        rov = self.rov
        after, patches = self.settled_ns(), []
        for _ in range(frames):
            msg = await rov.next_frame(after, timeout_s=FRAME_TIMEOUT_S)
            if msg is None:
                break
            after = msg.stamp_ns
            if msg.gripper_patch:
                patches.append(np.asarray(msg.gripper_patch, float))
        return np.median(np.asarray(patches), axis=0) if patches else None

    async def learn_empty_gripper(self) -> None:
        """Close the empty gripper over the basket and remember how it looks (what is in the
        basket and the seabed below show behind it), to tell later whether a grasp holds
        something; done again before each grasp."""
        rov, busy = self.rov, self.arm_busy
        self.arm_busy = True
        try:
            await self.park()
            await rov.arm.grip("close")
            self.empty_gripper = await self.look_at_gripper()
            await rov.arm.grip("open")
        finally:
            self.arm_busy = busy

    def gripper_difference(self, patch: np.ndarray | None) -> float | None:
        """Mean grey-level change between the fingers from the empty gripper (None: unknown)."""
        if patch is None or self.empty_gripper is None or patch.shape != self.empty_gripper.shape:
            return None
        return float(np.abs(patch - self.empty_gripper).mean())

    def _nearest(self, detections, target: Target, radius_m: float):
        """The detection nearest the target: of its species if one is within ``radius_m``,
        else of any species within half of it (seen from higher up, a species can be
        mistaken). Returns (detection, ned, distance) or None."""
        best = None
        for det in detections:
            ned = self.detection_ned(det)
            if ned is None or det.position_arm_m is None:
                continue
            d = target.distance_to(float(ned[0]), float(ned[1]))
            limit = radius_m if det.species == target.species else radius_m / 2
            rank = (det.species != target.species, d)
            if d <= limit and (best is None or rank < best[3]):
                best = (det, ned, d, rank)
        return None if best is None else best[:3]

    async def _reacquire(self, target: Target, radius_m: float, first: bool = False) -> Seen | None:
        """The target in fresh frames (medians over ``frames_to_confirm``), or None. Close
        up, its species is what most of these frames say. Before the first grasp it must be
        seen in ``frames_to_confirm`` of them, surely (perception's ``min_confidence``): up
        close a real animal shows in nearly every frame, a glint of sand that looked like
        one from higher up does not, and the arm is not sent to close on it."""
        rov, s = self.rov, self.rov.settings
        after = self.settled_ns()
        arm_pts, neds, sizes, kinds, sure = [], [], [], [], []
        looked = 0
        while looked < 2 * s.frames_to_confirm and len(arm_pts) < s.frames_to_confirm:
            msg = await rov.next_frame(after, timeout_s=FRAME_TIMEOUT_S)
            if msg is None:
                break
            after, looked = msg.stamp_ns, looked + 1
            found = self._nearest(msg.detections, target, radius_m)
            if found is not None:
                arm_pts.append(found[0].position_arm_m)
                neds.append(found[1])
                sizes.append(found[0].size_m)
                kinds.append(found[0].species)
                sure.append(found[0].confidence)
        need = s.frames_to_confirm if first else max(2, s.frames_to_confirm // 2 + 1)
        if len(arm_pts) < need:
            self.last_look = f"{len(arm_pts)} of {looked} frames"
            return None
        if first and statistics.median(sure) < s.min_confidence:
            self.last_look = f"seen, but only {statistics.median(sure):.2f} sure"
            return None
        species = max(set(kinds), key=kinds.count)
        if species != target.species:
            rov.runtime.event(
                "info",
                target_id=target.id,
                species=species,
                detail=f"#{target.id} is a {species} up close, not a {target.species}",
            )
            target.species = species
        sizes = [v for v, k in zip(sizes, kinds, strict=True) if k == species]
        known = [v for v in sizes if v is not None]
        ned = np.median(np.asarray(neds, float), axis=0)
        return Seen(
            np.median(np.asarray(arm_pts, float), axis=0),
            ned if rov.vehicle.has_dvl else None,
            statistics.median(known) if known else None,
            (float(ned[0]), float(ned[1])),
        )

    def position_age_s(self) -> float | None:
        """How old the vehicle's DVL fix is now (None without one)."""
        rov, t = self.rov, self.rov.telemetry
        if t is None or t.position_ned_m is None or not rov.vehicle.has_dvl:
            return None
        return rov.clock.now() - (t.stamp_ns / 1e9 - (t.local_position_age_s or 0.0))

    async def _fresh_position(self) -> None:
        """Wait for a fresh DVL fix to aim with; AimLost when none comes."""
        if self.position_age_s() is None:
            return  # no DVL: the aim does not follow the vehicle
        fresh = await self.rov.until(
            lambda: (self.position_age_s() or 0.0) <= FRESH_POSITION_S, 3.0, poll_s=0.05
        )
        if not fresh:
            raise AimLost(f"the vehicle's position is {self.position_age_s():.1f} s old")

    async def _plan(self, target: Target, seen: Seen, ahead_s: float = 0.0) -> GraspPlan:
        """The grasp where the target is now (from a fresh DVL fix); AimLost when the drift
        took it out of reach."""
        await self._fresh_position()
        try:
            return plan_grasp(self.arm_point_now(seen, ahead_s), target.species, seen.size_m)
        except MissionError as exc:
            raise AimLost(str(exc)) from None

    async def _grasp(self, target: Target, seen: Seen, tries: int) -> bool:
        rt = self.rov.runtime
        spot = seen.spot_ne
        k = target.attempts + 1
        rt.enter("pick", f"{target.species} #{target.id}: try {k} of {tries}", target.id)
        self.arm_busy = True
        try:
            return await self._reach_and_grasp(target, seen, tries, k, spot)
        finally:
            self.arm_busy = False

    async def _reach_and_grasp(
        self, target: Target, seen: Seen, tries: int, k: int, spot: tuple[float, float]
    ) -> bool:
        rov, rt = self.rov, self.rov.runtime
        counts = rt.record.counts
        # the closed, empty gripper as seen here and now: the seabed shows through the basket
        # behind it, and differs from place to place
        await self.learn_empty_gripper()
        await rov.arm.grip("open")
        first = await self._plan(target, seen)
        await rov.arm.goto(first.hover_m, TRAVEL_SPEED_M_S)
        # the vehicle drifted while the arm travelled: aim again, where the target will be
        plan = await self._plan(target, seen, REACH_S + CLOSE_S)
        await rov.arm.goto(plan.grasp_m, REACH_SPEED_M_S)
        plan = await self._correct(target, seen, plan)
        if math.dist(plan.grasp_m[:2], first.grasp_m[:2]) > MAX_DRIFT_M:
            raise AimLost(
                f"the vehicle drifted {math.dist(plan.grasp_m[:2], first.grasp_m[:2]):.2f} m "
                "while the arm reached"
            )
        target.attempts += 1
        counts.grasps += 1
        if target.attempts == 1:
            counts.attempts += 1
        drift = (self.arm_point_now(seen) - seen.arm_m) * 1e3
        rt.event(
            "pick_attempt",
            species=target.species,
            target_id=target.id,
            attempt=k,
            detail=f"grasp at ({', '.join(f'{v:.3f}' for v in plan.grasp_m)}) m arm_mount, "
            f"drift ({drift[0]:.0f}, {drift[1]:.0f}) mm, a correction takes {self.correct_s:.2f} s",
        )
        await rov.arm.grip("close")
        await rov.arm.goto(plan.lift_m, TRAVEL_SPEED_M_S)
        await self.park()
        diff = self.gripper_difference(await self.look_at_gripper())
        # open over the basket before looking at the spot: while the gripper is shut perception
        # drops what lies near what it may hold (seen in sim dives: nothing at the spot, so
        # every failed grasp passed for "gone"); what it holds falls into the basket
        await rov.arm.grip("open")
        there, empty = await self._verify(target, spot)
        verdict = spot_verdict(there, empty)
        taken = grasp_taken(diff, verdict)
        why = (
            "in the gripper"
            if taken
            else "still on the seabed"
            if verdict == "there"
            else "gone from the seabed but not in the gripper"
            if verdict == "gone"
            else "not seen in the gripper"
        )
        rt.event(
            "pick_result",
            ok=taken,
            species=target.species,
            target_id=target.id,
            attempt=k,
            detail=f"#{target.id} {why}"
            + ("" if diff is None else f" (the view between the fingers changed by {diff:.0f})")
            + f"; an animal at the spot in {there} of {there + empty} frames",
        )
        if taken:
            target.status = "picked"
            rov.holding = target
            counts.picked += 1
            self._forget_doubles(target)
            return True
        # what was held (a grasp the checks missed) is in the basket now, and the basket behind
        # the empty gripper looks different
        await self.learn_empty_gripper()
        rt.enter("settle", f"retry #{target.id}", target.id)
        return False

    async def _correct(self, target: Target, seen: Seen, plan: GraspPlan) -> GraspPlan:
        """Re-aim until the gripper is where the target will be when the fingers shut: each
        check looks ``CLOSE_S`` ahead (close now?), each correction its measured duration more.
        The vehicle's station keeping wanders a few cm/s: the shorter the look ahead, the
        smaller the error of carrying it on at the DVL's velocity."""
        rov = self.rov
        for _ in range(MAX_CORRECTIONS):
            now = await self._plan(target, seen, CLOSE_S)
            if math.dist(now.grasp_m[:2], plan.grasp_m[:2]) <= CORRECT_M:
                break
            plan = await self._plan(target, seen, self.correct_s + CLOSE_S)
            started = rov.clock.now()
            await rov.arm.goto(plan.grasp_m, CORRECT_SPEED_M_S)
            took = min(max(rov.clock.now() - started, 0.05), 2.0)
            self.correct_s += 0.3 * (took - self.correct_s)
        return plan

    def _forget_doubles(self, target: Target) -> None:
        """Other tracks next to a picked animal were probably it, placed a little off from
        higher up: they wait (lost) until they are seen again, which a real neighbour will be."""
        for t in self.rov.tracker.tracks:
            if (
                t is not target
                and t.status == "new"
                and t.distance_to(*target.position_ned_m) < DOUBLE_M
            ):
                t.status = "lost"

    async def _verify(self, target: Target, spot: tuple[float, float]) -> tuple[int, int]:
        """Fresh frames with an animal near the spot (its species within ``verify_radius_m``,
        any within half of it), and without:
        up to ``2 * frames_to_confirm`` of them, as many as re-finding looks at (an animal
        perception sees in only some frames must not pass for gone), stopping once it showed
        in ``SEEN_AGAIN``."""
        rov, s = self.rov, self.rov.settings
        after = self.settled_ns()
        empty = there = 0
        for _ in range(2 * s.frames_to_confirm):
            msg = await rov.next_frame(after, timeout_s=FRAME_TIMEOUT_S)
            if msg is None:
                break
            after = msg.stamp_ns
            near = False
            for det in msg.detections:  # the animal still there (or another one)
                ne = self.detection_ne(det)
                # a nudged animal of its species within the radius, any within half of it (a
                # stone or a shell beside it, taken for another species, is not the animal)
                limit = s.verify_radius_m / (1 if det.species == target.species else 2)
                if ne is not None and math.dist(ne, spot) <= limit:
                    near = True
            empty, there = empty + (not near), there + near
            if there >= SEEN_AGAIN:
                break
        if empty + there == 0:
            rov.runtime.event(
                "error", detail="no perception frames to check the grasp", target_id=target.id
            )
        return there, empty

    # -- place -----------------------------------------------------------------------------
    async def place(self) -> bool:
        rov, rt = self.rov, self.rov.runtime
        held = rov.holding
        if held is None:
            raise MissionError("place: the gripper holds nothing")
        rt.enter("place", f"{held.species} #{held.id} into the basket", held.id)
        self.arm_busy = True
        try:
            await rov.arm.goto(self.basket_arm_m, TRAVEL_SPEED_M_S)
            await rov.arm.grip("open")
        finally:
            self.arm_busy = False
        rov.holding = None
        rov.basket.add(held.species)
        rt.record.counts.placed += 1
        await self.learn_empty_gripper()  # the basket behind the gripper has changed
        rt.record.species_placed[held.species] = rt.record.species_placed.get(held.species, 0) + 1
        rt.event(
            "place",
            species=held.species,
            target_id=held.id,
            detail=f"#{held.id} in the basket ({rov.basket.count}/{rov.basket.capacity})",
        )
        return True
