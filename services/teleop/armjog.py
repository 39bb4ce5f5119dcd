"""Arm mode: the sticks move the gripper target in the arm frame at a set speed, kept inside
the workspace through the inverse kinematics. Pure (no I/O).

Frame ``arm_mount`` (shared/frames.py): x forward, y to port, z up, the arm hanging towards -z.
A target the sticks push out of the workspace is replaced by the nearest reachable point
(``shared.kinematics.nearest_reachable``), so the target slides along the workspace's edge.
"""

from __future__ import annotations

import numpy as np

from shared.kinematics import ArmGeometry, nearest_reachable, reachable

# the arm straight down at mid-stroke: the paper's 300 mm arm (2 x 100 mm + 100 mm)
HOME_M = (0.0, 0.0, -0.30)


class ArmJog:
    def __init__(self, geometry: ArmGeometry | None = None, home_m=HOME_M) -> None:
        self.geometry = geometry
        self.home_m = np.asarray(home_m, float)
        self.target: np.ndarray | None = None
        self.clamped = False

    def start(self, from_m=None) -> np.ndarray:
        """Start jogging from the arm's current tip (or home when it is unknown)."""
        p = self.home_m if from_m is None else np.asarray(from_m, float).reshape(3)
        if not np.all(np.isfinite(p)):
            p = self.home_m
        self.target = self._clamp(p)
        return self.target

    def _clamp(self, p: np.ndarray) -> np.ndarray:
        if bool(reachable(p, self.geometry)):
            self.clamped = False
            return p.copy()
        self.clamped = True
        return nearest_reachable(p, self.geometry)

    def step(self, velocity_m_s, dt_s: float) -> tuple[np.ndarray, bool]:
        """Move the target by ``velocity * dt``; returns (target, moved)."""
        if self.target is None:
            self.start()
        v = np.asarray(velocity_m_s, float).reshape(3)
        assert self.target is not None
        if not np.any(v) or dt_s <= 0:
            return self.target, False
        new = self._clamp(self.target + v * min(dt_s, 0.2))  # a late poll never jumps far
        moved = bool(np.any(np.abs(new - self.target) > 1e-6))
        self.target = new
        return new, moved
