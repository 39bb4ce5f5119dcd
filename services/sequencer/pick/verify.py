"""Verifying a grasp: perception judges (``perception/cmd/judge_grasp``, services/perception/
grasp.py), the sequencer moves the arm between its looks and acts on the verdict.

reference: the empty gripper closed over the basket (before each grasp: the seabed shows
through the basket behind it, and differs from place to place); gripper: closed on the target,
back over the basket; a stone is dropped back beside the basket's image, never into it; spot:
the gripper opened over the basket (what it held falls in), the spot looked at.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from services.sequencer.checks import MissionError
from services.sequencer.links import wall_timeout
from shared.bus import CommandFailed
from shared.messages import GraspVerdict, JudgeGrasp
from shared.topics import topic

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker
    from services.sequencer.pick.sight import Seen
    from services.sequencer.picking import GraspPlan
    from services.sequencer.tracker import Target

JUDGE = topic("perception/cmd/judge_grasp")
GRIPPER_FRAMES = 2  # frames whose median shows the gripper's view


async def judge(p: Picker, step: str, target: Target | None = None, **fields: Any) -> GraspVerdict:
    """Ask perception for one step's verdict; MissionError when it cannot answer."""
    s = p.rov.settings
    req = JudgeGrasp(
        step=step,  # type: ignore[arg-type]
        after_ns=p.settled_ns(),
        timeout_s=s.frame_timeout_s,
        track_id=None if target is None else target.track_id,
        target_id=None if target is None else target.id,
        species=None if target is None else target.species,  # type: ignore[arg-type]
        **fields,
    )
    try:
        return await p.rov.bus.arequest(
            JUDGE, req, timeout=wall_timeout(p.rov.clock, s.judge_timeout_s)
        )
    except CommandFailed as exc:
        raise MissionError(f"perception/cmd/judge_grasp ({step}): {exc.reason}") from None


async def learn_empty_gripper(p: Picker) -> None:
    """Close the empty gripper over the basket and have perception learn how it looks."""
    rov, busy = p.rov, p.arm_busy
    p.arm_busy = True
    try:
        await p.park()
        await rov.arm.grip("close")
        await judge(p, "reference", frames=GRIPPER_FRAMES)
        await rov.arm.grip("open")
    finally:
        p.arm_busy = busy


async def verify(p: Picker, target: Target, seen: Seen, plan: GraspPlan, k: int) -> bool:
    """The closed gripper is over the basket: judge, drop a stone away from the basket, open
    over it, judge the spot; True when the gripper held the animal."""
    rov, rt, s = p.rov, p.rov.runtime, p.rov.settings
    counts = rt.record.counts
    look = await judge(p, "gripper", target, frames=GRIPPER_FRAMES)
    if look.verdict == "stone":
        counts.stones_tried += 1
        await rov.arm.goto(plan.lift_m, s.arm_travel_speed_m_s)  # back over the spot
        await rov.arm.grip("open")
        await p.park()
        verdict = look
    else:
        # open over the basket before looking at the spot: while the gripper is shut
        # perception drops what lies near what it may hold; what it holds falls in
        await rov.arm.grip("open")
        spot = {"spot_ned_m": seen.spot_ne} if rov.vehicle.has_dvl else {}
        if seen.spot_body is not None:
            spot["spot_base_link_m"] = seen.spot_body
        if not spot:
            spot = {"spot_ned_m": seen.spot_ne}
        verdict = await judge(
            p, "spot", target, radius_m=s.verify_radius_m, frames=2 * s.frames_to_confirm, **spot
        )
        if verdict.spot_frames == 0:
            rt.event("error", detail="no perception frames to check the grasp", target_id=target.id)
    taken = verdict.verdict == "held"
    rt.event(
        "pick_result",
        ok=taken,
        species=target.species,
        target_id=target.id,
        attempt=k,
        detail=f"#{target.id} {verdict.verdict} ({verdict.confidence:.2f}): {verdict.detail}",
    )
    if taken:
        counts.held += 1
    return taken
