"""Visual servoing (the ``pick`` state's last approach): the arm over the target, perception
measures the target's offset from the tip in each top-camera frame (``perception/servo``) and
the controller (servo_control.py) corrects the arm's goal until it is under ``servo_done_m``;
then the fingers close. Without perception's servo command (or with ``servo = false``) the
last approach is dead reckoning: the DVL re-aims of reach.py's ``correct``.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np

from services.sequencer.checks import MissionError
from services.sequencer.links import wall_timeout
from services.sequencer.pick.reach import arm_point_now, correct
from services.sequencer.pick.servo_control import ServoController
from services.sequencer.picking import GraspPlan
from shared.bus import CommandFailed, CommandUnavailable
from shared.frames import arm_to_body
from shared.messages import ServoTarget
from shared.messages.mission import visible_height_m
from shared.topics import topic

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker
    from services.sequencer.pick.sight import Seen
    from services.sequencer.tracker import Target

SERVO_CMD = topic("perception/cmd/servo")


async def _command(p: Picker, req: ServoTarget) -> None:
    timeout = wall_timeout(p.rov.clock, p.rov.settings.judge_timeout_s)
    await p.rov.bus.arequest(SERVO_CMD, req, timeout=timeout)


async def servo(p: Picker, target: Target, seen: Seen, plan: GraspPlan) -> GraspPlan:
    """Correct the grasp on the camera until the target is under the tip; returns the plan
    closed on (the grasp point moved by the corrections)."""
    rov, rt, s = p.rov, p.rov.runtime, p.rov.settings
    if not s.servo or p.no_servo:
        return await correct(p, target, seen, plan)
    body = arm_to_body(np.asarray(seen.arm_m, float))
    req = ServoTarget(
        target_id=target.id,
        track_id=target.track_id,
        position_ned_m=None if seen.ned_m is None else tuple(float(v) for v in seen.ned_m),
        position_base_link_m=tuple(float(v) for v in body),  # type: ignore[arg-type]
        height_m=min(visible_height_m(target.species, seen.size_m), 0.5),
    )
    try:
        await _command(p, req)
    except CommandUnavailable:
        p.no_servo = True
        rt.event(
            "info", target_id=target.id, detail="perception offers no servoing: dead reckoning"
        )
        return await correct(p, target, seen, plan)
    except CommandFailed as exc:
        raise MissionError(f"perception/cmd/servo: {exc.reason}") from None
    ctl = ServoController(
        plan.grasp_m,
        gain=s.servo_gain,
        done_m=s.servo_done_m,
        confirm=2,
        max_moves=s.servo_max_moves,
        max_step_m=s.servo_max_step_m,
    )
    ctl.settled(p.settled_ns() / 1e9)
    first: float | None = None
    try:
        after, misses = p.settled_ns(), 0
        while True:
            msg = await rov.next_servo(after, timeout_s=s.frame_timeout_s)
            if msg is None:
                raise MissionError("no perception/servo measurement in time")
            after = msg.stamp_ns
            if msg.offset_arm_m is None:
                misses += 1
                if misses > 2 * s.frames_to_confirm:
                    rt.event("error", target_id=target.id, detail=f"servo: {msg.detail}")
                    return await correct(p, target, seen, plan)  # the tip is not in view
                continue
            first = msg.offset_m if first is None else first
            ahead = arm_point_now(p, seen, s.close_s)
            ff = (0.0, 0.0)
            if msg.target_arm_m is not None and seen.ned_m is not None:
                ff = (ahead[0] - msg.target_arm_m[0], ahead[1] - msg.target_arm_m[1])
            step = ctl.update(msg.stamp_ns / 1e9, msg.offset_arm_m, ff)
            if step.done:
                break
            if step.move:
                await rov.arm.goto(step.goal_m, s.arm_correct_speed_m_s)
                ctl.settled(p.settled_ns() / 1e9)
                after = p.settled_ns()
    finally:
        with contextlib.suppress(CommandFailed):
            await _command(p, ServoTarget(active=False, target_id=target.id))
    rt.event(
        "info",
        target_id=target.id,
        detail=f"servo #{target.id}: {first * 1e3:.1f} mm -> {ctl.last_m * 1e3:.1f} mm "
        f"in {ctl.moves} moves ({step.detail})",
    )
    return GraspPlan(hover_m=plan.hover_m, grasp_m=step.goal_m, lift_m=plan.lift_m)
