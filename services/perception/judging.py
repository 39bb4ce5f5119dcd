"""``perception/cmd/judge_grasp``: the grasp verdict's steps over perception's own frames
(the rules are grasp.py's). The sequencer moves the arm and asks; perception looks and judges.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

from services.perception.grasp import (
    GraspRules,
    confidence,
    grasp_taken,
    looks_like_stone,
    median_patch,
    spot_verdict,
    view_change,
)
from shared.bus import Reject
from shared.messages import GraspVerdict, JudgeGrasp, Targets

POLL_S = 0.05


class GraspJudge:
    """Answers the three steps; ``frames`` is the deque of perception's newest outputs."""

    def __init__(
        self,
        clock: Any,
        frames: deque[Targets],
        rules: GraspRules,
        publish: Callable[[GraspVerdict], None] = lambda v: None,
    ) -> None:
        self.clock, self.frames, self.rules, self.publish = clock, frames, rules, publish
        self.reference = None  # the closed, empty gripper as seen over the basket
        self.gripper: tuple[float | None, bool] | None = None  # the last gripper step's look

    async def next_frame(self, after_ns: int, deadline_s: float) -> Targets | None:
        while True:
            for msg in list(self.frames):
                if msg.stamp_ns > after_ns:
                    return msg
            if self.clock.now() >= deadline_s:
                return None
            await self.clock.sleep(POLL_S)

    async def _patches(self, req: JudgeGrasp) -> tuple[list[list[int]], int]:
        deadline = max(self.clock.now(), req.after_ns / 1e9) + req.timeout_s
        after, patches, looked = req.after_ns, [], 0
        while looked < req.frames:
            msg = await self.next_frame(after, deadline)
            if msg is None:
                break
            after, looked = msg.stamp_ns, looked + 1
            if msg.gripper_patch:
                patches.append(msg.gripper_patch)
        return patches, looked

    async def handle(self, req: JudgeGrasp) -> GraspVerdict:
        base = dict(step=req.step, track_id=req.track_id, target_id=req.target_id)
        if req.step == "reference":
            patches, looked = await self._patches(req)
            self.reference, self.gripper = median_patch(patches), None
            known = self.reference is not None
            return GraspVerdict(
                **base,
                verdict="unknown",
                frames=looked,
                detail="the empty gripper's view learned"
                if known
                else f"the gripper not seen in {looked} frames",
            )  # type: ignore[arg-type]
        if req.step == "gripper":
            patches, looked = await self._patches(req)
            patch = median_patch(patches)
            change = view_change(patch, self.reference)
            stone = (
                change is not None
                and change >= self.rules.held_change
                and looks_like_stone(patch, self.reference, self.rules)
            )
            self.gripper = None if stone else (change, stone)
            verdict = "stone" if stone else "unknown"
            why = "no view of the empty gripper to compare" if change is None else "looked"
            reply = GraspVerdict(
                **base,
                verdict=verdict,
                confidence=0.7 if stone else 0.0,
                view_change=None if change is None else round(change, 2),
                frames=looked,
                detail=f"a stone between the fingers (the view changed by {change:.0f})"
                if stone
                else why,
            )  # type: ignore[arg-type]
            return self._publish(reply) if stone else reply  # a stone: the verdict is final
        return self._publish(await self._spot(req, base))

    def _publish(self, verdict: GraspVerdict) -> GraspVerdict:
        self.publish(verdict)
        return verdict

    async def _spot(self, req: JudgeGrasp, base: dict[str, Any]) -> GraspVerdict:
        if req.spot_ned_m is None and req.spot_base_link_m is None:
            raise Reject("the spot step needs spot_ned_m or spot_base_link_m")
        change, stone = self.gripper or (None, False)
        self.gripper = None
        deadline = max(self.clock.now(), req.after_ns / 1e9) + req.timeout_s
        after, there, empty = req.after_ns, 0, 0
        for _ in range(req.frames):
            msg = await self.next_frame(after, deadline)
            if msg is None:
                break
            after = msg.stamp_ns
            near = any(self._near(det, req) for det in msg.detections)
            there, empty = there + near, empty + (not near)
            if there >= self.rules.seen_again:
                break
        if there + empty == 0 and change is None:
            return GraspVerdict(**base, verdict="unknown", detail="no frames to judge the grasp")  # type: ignore[arg-type]
        spot = spot_verdict(there, empty, self.rules)
        if stone:
            verdict, taken = "stone", False
        else:
            taken = grasp_taken(change, spot, self.rules)
            verdict = "held" if taken else "missed"
        why = (
            "a stone in the gripper"
            if stone
            else "in the gripper"
            if taken
            else "still on the seabed"
            if spot == "there"
            else "gone from the seabed but not in the gripper"
            if spot == "gone"
            else "not seen in the gripper"
        )
        return GraspVerdict(
            **base,
            verdict=verdict,
            confidence=0.7 if stone else confidence(change, spot, taken, self.rules),
            view_change=None if change is None else round(change, 2),
            spot_frames=there + empty,
            spot_seen=there,
            frames=there + empty,
            detail=why
            + ("" if change is None else f" (the view between the fingers changed by {change:.0f})")
            + f"; an animal at the spot in {there} of {there + empty} frames",
        )  # type: ignore[arg-type]

    @staticmethod
    def _near(det: Any, req: JudgeGrasp) -> bool:
        """An animal of its species within the radius of the spot, any within half of it (a
        stone or a shell beside it, taken for another species, is not the animal)."""
        limit = req.radius_m / (1 if req.species is None or det.species == req.species else 2)
        if req.spot_ned_m is not None and det.position_ned_m is not None:
            return math.dist(det.position_ned_m[:2], req.spot_ned_m) <= limit
        if req.spot_base_link_m is not None and det.position_base_link_m is not None:
            return math.dist(det.position_base_link_m[:2], req.spot_base_link_m) <= limit
        return False
