"""Closing (the ``pick`` state's second half): the fingers shut where the reach put them, the
arm lifts and carries what it holds over the basket, where perception looks at it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from services.sequencer.pick.reach import arm_point_now

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker
    from services.sequencer.pick.sight import Seen
    from services.sequencer.picking import GraspPlan
    from services.sequencer.tracker import Target


async def close(p: Picker, target: Target, seen: Seen, plan: GraspPlan, k: int) -> None:
    """Count the closure, close, lift and park over the basket."""
    rov, rt, s = p.rov, p.rov.runtime, p.rov.settings
    counts = rt.record.counts
    target.attempts += 1
    counts.grasps += 1
    if target.attempts == 1:
        counts.attempts += 1
    drift = (arm_point_now(p, seen) - seen.arm_m) * 1e3
    rt.event(
        "pick_attempt",
        species=target.species,
        target_id=target.id,
        attempt=k,
        detail=f"grasp at ({', '.join(f'{v:.3f}' for v in plan.grasp_m)}) m arm_mount, "
        f"drift ({drift[0]:.0f}, {drift[1]:.0f}) mm, a correction takes {p.correct_s:.2f} s",
    )
    await rov.arm.grip("close")
    await rov.arm.goto(plan.lift_m, s.arm_travel_speed_m_s)
    await p.park()
