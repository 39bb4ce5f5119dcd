"""Pick geometry (pure): where the vehicle sits over a target, and the arm's points.

The soft gripper hangs straight down from the tip (the arm's opposite bending keeps it
vertical), so a grasp puts the tip (the gripper's palm) just above the animal's top with the
gripper's axis through its centre; the fingers close around the body. The animal's height is
estimated from its species and seen size; part of it may be buried, which the clearance and
the gripper's length absorb.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sequencer.checks import MissionError
from shared.kinematics import reachable
from shared.messages.mission import visible_height_m


@dataclass(frozen=True)
class GraspPlan:
    """Tip points in arm_mount (m): above the target, at the grasp, and lifted clear."""

    hover_m: tuple[float, float, float]
    grasp_m: tuple[float, float, float]
    lift_m: tuple[float, float, float]


def plan_grasp(
    seabed_point_arm_m: np.ndarray | tuple[float, float, float],
    species: str,
    size_m: float | None,
    clearance_m: float = 0.005,
    hover_m: float = 0.05,
    geometry: object = None,
) -> GraspPlan:
    """Arm points for a target seen at ``seabed_point_arm_m`` (its centre on the seabed).

    Raises ``MissionError`` when the grasp point is out of reach (the vehicle must move or
    settle lower/higher first); the hover and lift points are raised no higher than the
    workspace allows.
    """
    x, y, z_seabed = (float(v) for v in seabed_point_arm_m)
    if not all(math.isfinite(v) for v in (x, y, z_seabed)):
        raise MissionError("target position is not finite")
    grasp = (x, y, z_seabed + visible_height_m(species, size_m) + clearance_m)
    if not reachable(np.array(grasp), geometry):
        raise MissionError(
            f"grasp point ({x:.3f}, {y:.3f}, {grasp[2]:.3f}) m in arm_mount is out of reach"
        )
    # highest reachable point above the grasp, at most hover_m up
    ups = grasp[2] + np.linspace(hover_m, 0.0, 11)
    pts = np.column_stack([np.full(11, x), np.full(11, y), ups])
    ok = reachable(pts, geometry)
    hover = tuple(pts[int(np.argmax(ok))]) if ok.any() else grasp
    return GraspPlan(hover_m=hover, grasp_m=grasp, lift_m=hover)  # type: ignore[arg-type]


def vehicle_goal_ned(
    target_ne_m: tuple[float, float],
    yaw_rad: float,
    point_body_xy_m: tuple[float, float],
) -> tuple[float, float]:
    """Where the vehicle (base_link origin) must be so ``target`` lies under the body point
    ``point_body_xy_m`` (e.g. the arm mount) at heading ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    bx, by = point_body_xy_m
    return target_ne_m[0] - (c * bx - s * by), target_ne_m[1] - (s * bx + c * by)


def horizontal_offset_m(point_arm_m: np.ndarray | tuple[float, float, float]) -> float:
    """Distance of an arm_mount point from the arm's axis."""
    return math.hypot(float(point_arm_m[0]), float(point_arm_m[1]))
