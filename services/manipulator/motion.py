"""Motions of the tip (pure): planned, timed and checked before anything moves.

A :class:`Motion` is a list of tip targets (arm_mount, m) at most ``spacing`` apart (the paper:
0.5 mm), their times at the commanded speed, and the differential chamber pressures p0
(bending 1-3, elongation) that put the model's tip there. Every point is solved and its
pressures checked against the limits at the current depth (kinematics' Eq. 15 check, with the
service's margin) before the motion is accepted; any bad point refuses the whole motion, with
the reason naming it.

A goto is a straight line when the line stays inside the workspace; otherwise (the workspace
is a curved plate, a chord can leave it) it interpolates the chamber lengths, which always
stays within the limits (they are convex in the lengths), and re-times the resulting curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from shared.kinematics import (
    ArmGeometry,
    Calibration,
    DepthCompensation,
    UnreachableError,
    forward,
    inverse,
    plan,
)
from shared.kinematics.trajectory import SPACING_M, arc_points, line_points

AT_START_M = 0.5e-3  # closer than this to a path's start: no approach move


@dataclass(frozen=True, eq=False)
class Motion:
    t_s: np.ndarray  # (N,) from the motion's start
    points_m: np.ndarray  # (N, 3)
    differential_pa: np.ndarray  # (N, 4)
    path_start_s: float = 0.0  # where the requested path begins (after the approach)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def target_m(self) -> np.ndarray:
        return self.points_m[-1]

    def __len__(self) -> int:
        return len(self.t_s)

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(point, p0) at time ``t_s``, linear between the planned points; the end after it."""
        t = self.t_s
        if t_s >= t[-1]:
            return self.points_m[-1], self.differential_pa[-1]
        if t_s <= 0.0:
            return self.points_m[0], self.differential_pa[0]
        i = int(np.searchsorted(t, t_s, side="right")) - 1
        u = (t_s - t[i]) / (t[i + 1] - t[i])
        point = self.points_m[i] + u * (self.points_m[i + 1] - self.points_m[i])
        p0 = self.differential_pa[i] + u * (self.differential_pa[i + 1] - self.differential_pa[i])
        return point, p0

    def then(self, other: Motion) -> Motion:
        """This motion followed by ``other`` (which starts where this one ends)."""
        offset = self.duration_s
        return Motion(
            np.concatenate([self.t_s, other.t_s[1:] + offset]),
            np.concatenate([self.points_m, other.points_m[1:]]),
            np.concatenate([self.differential_pa, other.differential_pa[1:]]),
            path_start_s=offset + other.path_start_s,
        )


class Planner:
    """Plans motions for one arm (geometry, calibration) against one set of pressure limits."""

    def __init__(
        self,
        geometry: ArmGeometry,
        calibration: Calibration,
        compensation: DepthCompensation,
        max_points: int = 100_000,
    ) -> None:
        self.geometry, self.calibration = geometry, calibration
        self.compensation, self.max_points = compensation, max_points
        g = geometry
        self.rest_lengths_m = np.array([g.bending_length_m] * 3 + [g.elongation_min_m])
        self.rest_point_m = forward(self.rest_lengths_m, g)

    def _check_length(self, length_m: float, spacing_m: float) -> None:
        """Refuse a path too long for ``max_points`` before sampling it: a far target (any
        finite point decodes) would otherwise allocate billions of points first."""
        n = math.ceil(length_m / spacing_m) + 1 if math.isfinite(length_m) else math.inf
        if n > self.max_points:
            raise ValueError(
                f"path of {n:.0f} points ({length_m:.3g} m at {spacing_m * 1e3:g} mm spacing) "
                f"exceeds the limit of {self.max_points}"
            )

    def _timed(self, points: np.ndarray, speed_m_s: float, depth_m: float) -> Motion:
        if len(points) > self.max_points:
            raise ValueError(f"path of {len(points)} points exceeds the limit of {self.max_points}")
        traj = plan(points, speed_m_s, geometry=self.geometry, calibration=self.calibration,
                    depth_m=depth_m, compensation=self.compensation)  # fmt: skip
        p0 = self.calibration.lengths_to_pressures(traj.lengths_m)
        return Motion(traj.t_s, traj.points_m, p0)

    def line(
        self, start_m, end_m, speed_m_s: float, depth_m: float, spacing_m: float = SPACING_M
    ) -> Motion:
        """A straight line start -> end, or the chamber-length path when the line leaves the
        workspace (the end must be reachable)."""
        start, end = _point(start_m, "start"), _point(end_m, "target")
        self._check_length(math.dist(start, end), spacing_m)
        try:
            return self._timed(line_points(start, end, spacing_m), speed_m_s, depth_m)
        except UnreachableError:
            inverse(end, self.geometry)  # an unreachable target: refuse with its reason
        return self._length_path(start, end, speed_m_s, depth_m, spacing_m)

    def _length_path(self, start, end, speed_m_s, depth_m, spacing_m) -> Motion:
        a, b = inverse(start, self.geometry), inverse(end, self.geometry)
        coarse = forward(a + np.linspace(0, 1, 65)[:, None] * (b - a), self.geometry)
        length = float(np.sum(np.linalg.norm(np.diff(coarse, axis=0), axis=1)))
        n = max(2, math.ceil(1.05 * length / spacing_m) + 1)
        if n > self.max_points:
            raise ValueError(f"path of {n} points exceeds the limit of {self.max_points}")
        lengths = a + np.linspace(0, 1, n)[:, None] * (b - a)
        points = forward(lengths, self.geometry)
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        t = np.concatenate([[0.0], np.cumsum(steps)]) / speed_m_s
        p0 = self.calibration.lengths_to_pressures(lengths)
        self.compensation.compensate(p0, depth_m)  # raises PressureLimitError
        return Motion(t, points, p0)

    def path(
        self,
        kind: Literal["line", "arc", "polyline"],
        waypoints_m,
        speed_m_s: float,
        depth_m: float,
        *,
        start_m,
        spacing_m: float = SPACING_M,
        approach_speed_m_s: float | None = None,
        center_xy_m=(0.0, 0.0),
        clockwise: bool = False,
    ) -> Motion:
        """A line, arc or polyline, preceded by an approach move from ``start_m`` if needed."""
        pts = np.asarray(waypoints_m, float)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise ValueError("waypoints must be finite (x, y, z) points in m")
        if kind in ("line", "arc") and len(pts) != 2:
            raise ValueError(f"a {kind} takes exactly 2 points (start, end), got {len(pts)}")
        if len(pts) < 2:
            raise ValueError("a path needs at least 2 points")
        if kind == "arc":
            self._check_length(_arc_length_m(pts[0], pts[1], center_xy_m, clockwise), spacing_m)
            points = arc_points(pts[0], pts[1], spacing_m, center_xy_m=center_xy_m,
                                clockwise=clockwise)  # fmt: skip
        else:
            self._check_length(
                sum(math.dist(p, q) for p, q in zip(pts[:-1], pts[1:], strict=True)), spacing_m
            )
            parts = [line_points(a, b, spacing_m) for a, b in zip(pts[:-1], pts[1:], strict=True)]
            points = np.concatenate([parts[0], *(p[1:] for p in parts[1:])])
        try:
            path = self._timed(points, speed_m_s, depth_m)
        except UnreachableError as exc:
            exc.args = (f"{kind} refused: {exc}",)
            raise
        start = _point(start_m, "start")
        if np.linalg.norm(path.points_m[0] - start) <= AT_START_M:
            return path
        approach = self.line(start, path.points_m[0], approach_speed_m_s or speed_m_s, depth_m,
                             spacing_m)  # fmt: skip
        return approach.then(path)


def _point(p, name: str) -> np.ndarray:
    arr = np.asarray(p, float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite point (x, y, z) in m, got {p!r}")
    return arr


def _arc_length_m(a: np.ndarray, b: np.ndarray, center_xy_m, clockwise: bool) -> float:
    """The arc's length from a few samples, spaced by its bound (a full turn at the larger
    radius plus the radius and height changes) so they stay few however far the centre is."""
    cx, cy = (float(v) for v in center_xy_m)
    r0, r1 = math.hypot(a[0] - cx, a[1] - cy), math.hypot(b[0] - cx, b[1] - cy)
    bound = 2 * math.pi * max(r0, r1) + abs(r1 - r0) + abs(float(b[2] - a[2]))
    if not math.isfinite(bound) or bound <= 0.0:
        return bound
    coarse = arc_points(a, b, bound / 64, center_xy_m=(cx, cy), clockwise=clockwise)
    return float(np.sum(np.linalg.norm(np.diff(coarse, axis=0), axis=1)))
