"""Approaching and settling (the ``approach`` and ``settle`` states): the target under the
arm's axis (a DVL goto; without a DVL, a timed nudge), then the vehicle sinks to
``pick_altitude_m`` and holds, or — in a current above ``land_above_current_m_s`` — lands
(``vehicle/cmd/land``) and picks from the landed pose. A vehicle service that does not offer
landing yet leaves the vehicle hovering (an event says so).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from services.sequencer.links import LandUnavailable
from services.sequencer.picking import vehicle_goal_ned
from shared.frames import DEFAULT_MOUNTS

if TYPE_CHECKING:
    import numpy as np

    from services.sequencer.pick.picker import Picker
    from services.sequencer.tracker import Target


def current_m_s(p: Picker) -> float:
    """The bottom current as the vehicle reports it (when its telemetry has one), else as the
    mission was told (``current_m_s``)."""
    reported = getattr(p.rov.telemetry, "current_m_s", None)
    return float(reported) if reported is not None else p.rov.settings.current_m_s


def should_land(p: Picker) -> bool:
    """Land before reaching: the current is too strong to hover in, and landing is offered."""
    return not p.no_landing and current_m_s(p) > p.rov.settings.land_above_current_m_s


async def approach(p: Picker, target: Target, arm_point: np.ndarray | None = None) -> None:
    rov, s = p.rov, p.rov.settings
    await lift(p)
    p.step("approach", f"to {target.species} #{target.id}", target.id)
    await p.park()
    mount = DEFAULT_MOUNTS.arm_mount_m
    if rov.vehicle.has_dvl:
        goal = vehicle_goal_ned(target.position_ned_m, rov.heading_rad, (mount[0], mount[1]))
        await rov.vehicle.goto(
            goal[0],
            goal[1],
            tolerance_m=s.goto_tolerance_m,
            hold=True,
            timeout_s=min(s.step_timeout_s, s.approach_timeout_s),
        )
        return
    # No DVL: nudge by the offset seen in the body frame, with timed surge/sway.
    if arm_point is None:
        return
    dx, dy = float(arm_point[0]), -float(arm_point[1])  # arm_mount -> body x, y
    for axis, dist in (("x", dx), ("y", dy)):
        if abs(dist) > s.nudge_min_m:
            duration = abs(dist) / s.search_speed_m_s
            push = int(math.copysign(s.search_surge, dist))
            await rov.vehicle.move(**{axis: push}, duration_s=max(duration, 0.1))


async def settle(p: Picker, target: Target) -> None:
    rov, s = p.rov, p.rov.settings
    await rov.until(lambda: rov.altitude_m is not None, 5.0)  # a rangefinder dropout passes
    p.step("settle", f"{s.pick_altitude_m:.2f} m over #{target.id}", target.id)
    await rov.hold_altitude(
        s.pick_altitude_m, wait=True, tolerance_m=s.settle_tolerance_m, timeout_s=s.settle_timeout_s
    )
    if should_land(p):
        await land(p, target)


async def land(p: Picker, target: Target) -> None:
    rov, rt = p.rov, p.rov.runtime
    p.step("settle", f"landing by #{target.id} ({current_m_s(p):.1f} m/s current)", target.id)
    try:
        await rov.vehicle.land(timeout_s=rov.settings.settle_timeout_s)
    except LandUnavailable as exc:
        p.no_landing = True
        rt.event("info", target_id=target.id, detail=f"{exc}: hovering to pick")
        return
    p.landed = True
    rt.record.counts.landings += 1
    rt.event("navigation", target_id=target.id, detail=f"landed to pick #{target.id}")


async def lift(p: Picker) -> None:
    """Off the seabed again (before the vehicle moves)."""
    if p.landed:
        await p.rov.vehicle.lift(timeout_s=p.rov.settings.settle_timeout_s)
        p.landed = False
