"""Reaching (the ``pick`` state's first half): open, over the target, down onto it, and the
last corrections, each aimed where the target will be when the arm gets there.

With a DVL the target's ned point is seen from the vehicle's pose now (station keeping in a
current wanders a few cm while the arm moves), the DVL's position carried on at its velocity
over its age and the look-ahead. Without one the arm goes where the target was seen.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

import numpy as np

from services.sequencer.checks import MissionError
from services.sequencer.picking import GraspPlan, plan_grasp
from shared.frames import body_to_arm, ned_to_body

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker
    from services.sequencer.pick.sight import Seen
    from services.sequencer.tracker import Target


class AimLost(MissionError):
    """The target moved too far under the arm to trust the aim: settle and look again."""


def arm_point_now(p: Picker, seen: Seen, ahead_s: float = 0.0) -> np.ndarray:
    """Where the target is in arm_mount ``ahead_s`` from now."""
    rov = p.rov
    t = rov.telemetry
    if seen.ned_m is None or t is None or not rov.vehicle.has_dvl or t.position_ned_m is None:
        return seen.arm_m
    position = np.asarray(t.position_ned_m, float)
    if t.velocity_ned_m_s is not None:
        measured_s = t.stamp_ns / 1e9 - (t.local_position_age_s or 0.0)
        lead = min(max(rov.clock.now() - measured_s, 0.0), 0.5) + ahead_s
        position = position + np.asarray(t.velocity_ned_m_s, float) * lead
    return body_to_arm(ned_to_body(seen.ned_m, position, t.roll_rad, t.pitch_rad, t.yaw_rad))


def position_age_s(p: Picker) -> float | None:
    """How old the vehicle's DVL fix is now (None without one)."""
    rov, t = p.rov, p.rov.telemetry
    if t is None or t.position_ned_m is None or not rov.vehicle.has_dvl:
        return None
    return rov.clock.now() - (t.stamp_ns / 1e9 - (t.local_position_age_s or 0.0))


async def fresh_position(p: Picker) -> None:
    """Wait for a fresh DVL fix to aim with; AimLost when none comes."""
    if position_age_s(p) is None:
        return  # no DVL: the aim does not follow the vehicle
    limit = p.rov.settings.fresh_position_s
    if not await p.rov.until(lambda: (position_age_s(p) or 0.0) <= limit, 3.0, poll_s=0.05):
        raise AimLost(f"the vehicle's position is {position_age_s(p):.1f} s old")


async def aim(p: Picker, target: Target, seen: Seen, ahead_s: float = 0.0) -> GraspPlan:
    """The grasp where the target is now (from a fresh DVL fix); AimLost when the drift took
    it out of reach."""
    await fresh_position(p)
    try:
        return plan_grasp(arm_point_now(p, seen, ahead_s), target.species, seen.size_m)
    except MissionError as exc:
        raise AimLost(str(exc)) from None


Final = Callable[["Picker", "Target", "Seen", GraspPlan], Awaitable[GraspPlan]]


async def reach(p: Picker, target: Target, seen: Seen, final: Final | None = None) -> GraspPlan:
    """Open, go over the target, down onto it and correct (``final``: the last approach,
    visual servoing; default: the DVL re-aims of ``correct``); returns the plan closed on."""
    rov, s = p.rov, p.rov.settings
    await rov.arm.grip("open")
    first = await aim(p, target, seen)
    await rov.arm.goto(first.hover_m, s.arm_travel_speed_m_s)
    # the vehicle drifted while the arm travelled: aim again, where the target will be
    plan = await aim(p, target, seen, s.reach_s + s.close_s)
    await rov.arm.goto(plan.grasp_m, s.arm_reach_speed_m_s)
    plan = await (final or correct)(p, target, seen, plan)
    drift = math.dist(plan.grasp_m[:2], first.grasp_m[:2])
    if drift > s.max_drift_m:
        raise AimLost(f"the vehicle drifted {drift:.2f} m while the arm reached")
    return plan


async def correct(p: Picker, target: Target, seen: Seen, plan: GraspPlan) -> GraspPlan:
    """Re-aim until the gripper is where the target will be when the fingers shut: each check
    looks ``close_s`` ahead (close now?), each correction its measured duration more. Station
    keeping wanders a few cm/s: the shorter the look ahead, the smaller the error of carrying
    it on at the DVL's velocity."""
    rov, s = p.rov, p.rov.settings
    for _ in range(s.max_corrections):
        now = await aim(p, target, seen, s.close_s)
        if math.dist(now.grasp_m[:2], plan.grasp_m[:2]) <= s.correct_m:
            break
        plan = await aim(p, target, seen, p.correct_s + s.close_s)
        started = rov.clock.now()
        await rov.arm.goto(plan.grasp_m, s.arm_correct_speed_m_s)
        took = min(max(rov.clock.now() - started, 0.05), 2.0)
        p.correct_s += 0.3 * (took - p.correct_s)
    return plan
