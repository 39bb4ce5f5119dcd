"""Line and arc trajectories: time-stamped targets with their chamber lengths and pressures.

Paths are cut into points at most ``spacing_m`` apart (0.5 mm, as in the paper) and timed at a
constant speed (the paper: 32 mm/s for the line, 45 mm/s for the arc). Every point is solved
before anything moves: a path with any unreachable point, or any point whose pressures break a
limit after depth compensation, is refused with an error naming the first bad point.

The paper's Fig. 8 arc (A(-55, -35, -285) -> B(55, 35, -320) mm, "120 deg, radius 65 mm") does
not close: A and B are both 65.2 mm from the arm's axis and diametrically opposite in plan, so a
circle of radius 65 mm through both is centred on the axis and spans 180 deg, not 120 deg (a
120 deg arc of radius 65 mm has a 113 mm chord; A and B are 130 mm apart in plan). Our reading
(:func:`paper_arc`) keeps the two endpoints and the radius: a helical arc about the arm's axis,
radius 65.2 mm, counter-clockwise seen from above (through the -y side), sweeping 180 deg while z
goes linearly from -285 to -320 mm. See docs/kinematics.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .calibration import Calibration, default_calibration
from .depth import DepthCompensation, PressureLimitError
from .geometry import ArmGeometry, resolve
from .inverse import UnreachableError, _error, _solve_batch

SPACING_M = 0.5e-3
#: Finest spacing and most points a path may have: sizes are capped before anything is allocated.
MIN_SPACING_M = 0.1e-3
MAX_POINTS = 100_000
#: Tip speeds a trajectory may ask (the manipulator declares its speed params within these).
SPEED_RANGE_M_S = (0.001, 0.5)

PAPER_LINE_START_M = (-0.110, -0.064, -0.270)
PAPER_LINE_END_M = (0.110, 0.064, -0.295)
PAPER_LINE_SPEED_M_S = 0.032
PAPER_ARC_START_M = (-0.055, -0.035, -0.285)
PAPER_ARC_END_M = (0.055, 0.035, -0.320)
PAPER_ARC_SPEED_M_S = 0.045
PAPER_ARC_CENTER_XY_M = (0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A planned trajectory; unpacks as ``t_s, points_m, lengths_m, pressures_pa``.

    Attributes:
        t_s: (N,) time of each target from the start (s), by the distance along the samples.
        points_m: (N, 3) tip targets (m).
        lengths_m: (N, 4) chamber lengths (l1, l2, l3, le) (m).
        pressures_pa: (N, 4) channel commands (Pa, gauge) at ``depth_m``: the calibration's
            differential pressures plus the water head (Eq. 15); equal to the differential
            pressures at depth 0.
        depth_m: the depth the pressures are compensated for.
    """

    t_s: np.ndarray
    points_m: np.ndarray
    lengths_m: np.ndarray
    pressures_pa: np.ndarray
    depth_m: float = 0.0

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.t_s, self.points_m, self.lengths_m, self.pressures_pa))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def path_length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points_m, axis=0), axis=1)))


def _point(p: Any, name: str) -> np.ndarray:
    arr = np.asarray(p, float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite point (x, y, z) in m, got {p!r}")
    return arr


def _count(length_m: float, spacing_m: float) -> int:
    """Points of a path ``length_m`` long at most ``spacing_m`` apart, refused above
    :data:`MAX_POINTS` before anything is allocated."""
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be a finite number > 0, got {spacing_m:g}")
    if not length_m > 0:
        return 1
    steps = length_m / spacing_m - 1e-9
    if not steps + 1 <= MAX_POINTS:
        raise ValueError(
            f"a path of {length_m * 1e3:.6g} mm at {spacing_m * 1e3:g} mm spacing needs "
            f"{steps + 1:.3g} points, more than the {MAX_POINTS} allowed (use a larger spacing)"
        )
    return max(1, math.ceil(steps)) + 1


def line_points(start_m: Any, end_m: Any, spacing_m: float = SPACING_M) -> np.ndarray:
    """Points (N, 3) on the segment start -> end, evenly spaced, at most ``spacing_m`` apart
    (at most :data:`MAX_POINTS`, else ValueError)."""
    a, b = _point(start_m, "start"), _point(end_m, "end")
    n = _count(float(np.linalg.norm(b - a)), spacing_m)
    u = np.linspace(0.0, 1.0, n)[:, None]
    return a + u * (b - a)


def arc_points(
    start_m: Any,
    end_m: Any,
    spacing_m: float = SPACING_M,
    *,
    center_xy_m: Any = PAPER_ARC_CENTER_XY_M,
    clockwise: bool = False,
) -> np.ndarray:
    """Points (N, 3) on a helical arc about the vertical axis through ``center_xy_m``.

    The arc starts at ``start_m`` and ends at ``end_m``; its azimuth about the centre turns
    counter-clockwise seen from above (or clockwise) from the start's to the end's (a full turn
    when they are equal), its radius and z change linearly with the azimuth. Points are evenly
    spaced along the arc, at most ``spacing_m`` apart.
    """
    a, b = _point(start_m, "start"), _point(end_m, "end")
    cx, cy = (float(v) for v in center_xy_m)
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"center_xy_m must be finite, got ({cx:g}, {cy:g})")
    _count(0.0, spacing_m)
    r0 = math.hypot(a[0] - cx, a[1] - cy)
    r1 = math.hypot(b[0] - cx, b[1] - cy)
    if r0 < 1e-9 or r1 < 1e-9:
        raise ValueError("arc start and end must not lie on the arc's axis (radius 0)")
    a0 = math.atan2(a[1] - cy, a[0] - cx)
    a1 = math.atan2(b[1] - cy, b[0] - cx)
    sweep = (a0 - a1) % (2 * math.pi) if clockwise else (a1 - a0) % (2 * math.pi)
    if sweep < 1e-12:
        sweep = 2 * math.pi
    sweep = -sweep if clockwise else sweep

    def at(u: np.ndarray) -> np.ndarray:
        ang = a0 + u * sweep
        r = r0 + u * (r1 - r0)
        return np.stack(
            [cx + r * np.cos(ang), cy + r * np.sin(ang), a[2] + u * (b[2] - a[2])], axis=-1
        )

    fine_u = np.linspace(0.0, 1.0, 20001)
    fine = at(fine_u)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(fine, axis=0), axis=1))])
    n = max(2, _count(float(s[-1]), spacing_m))
    u = np.interp(np.linspace(0.0, s[-1], n), s, fine_u)
    u[0], u[-1] = 0.0, 1.0
    pts = at(u)
    pts[0], pts[-1] = a, b
    return pts


def plan(
    points_m: Any,
    speed_m_s: float,
    *,
    geometry: ArmGeometry | None = None,
    calibration: Calibration | None = None,
    depth_m: float = 0.0,
    compensation: DepthCompensation | None = None,
) -> Trajectory:
    """Time, solve and check a path of targets (N, 3) followed at ``speed_m_s``.

    Raises :class:`~shared.kinematics.UnreachableError` for the first unreachable point and
    :class:`~shared.kinematics.depth.PressureLimitError` for the first point whose pressures
    break a limit at ``depth_m``; both name the point (``index``) and its time.
    ``calibration`` defaults to the shipped one; ``compensation`` defaults to sea water with the
    calibration's differential limits.
    """
    g = resolve(geometry)
    cal = calibration or default_calibration()
    cal.check_geometry(g)
    comp = compensation or DepthCompensation.from_calibration(cal)
    if not speed_m_s > 0:
        raise ValueError(f"speed_m_s must be > 0, got {speed_m_s!r}")
    pts = np.asarray(points_m, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1 or not np.all(np.isfinite(pts)):
        raise ValueError("points_m must be a finite (N, 3) array")
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(steps)]) / speed_m_s
    lengths, theta, flags = _solve_batch(pts, g)
    bad = flags != 0
    if bad.any():
        i = int(np.argmax(bad))
        ctx = f"trajectory refused: point {i} of {len(pts)} (t = {t[i]:.3f} s):"
        raise _error(pts[i], int(flags[i]), lengths[i], float(theta[i]), g, index=i, context=ctx)
    differential = cal.lengths_to_pressures(lengths)
    try:
        pressures = comp.compensate(differential, depth_m)
    except PressureLimitError as exc:
        i = exc.index[0] if exc.index else 0
        p = ", ".join(f"{v * 1e3:.2f}" for v in pts[i])
        msg = str(exc).split(": ", 1)[-1] if exc.index else str(exc)
        exc.args = (
            f"trajectory refused: point {i} of {len(pts)} (t = {t[i]:.3f} s) at ({p}) mm: {msg}",
        )
        raise
    return Trajectory(t, pts, lengths, pressures, float(depth_m))


def line(
    start_m: Any, end_m: Any, speed_m_s: float, *, spacing_m: float = SPACING_M, **kwargs: Any
) -> Trajectory:
    """A straight line from ``start_m`` to ``end_m`` at ``speed_m_s``; see :func:`plan`."""
    return plan(line_points(start_m, end_m, spacing_m), speed_m_s, **kwargs)


def arc(
    start_m: Any,
    end_m: Any,
    speed_m_s: float,
    *,
    spacing_m: float = SPACING_M,
    center_xy_m: Any = PAPER_ARC_CENTER_XY_M,
    clockwise: bool = False,
    **kwargs: Any,
) -> Trajectory:
    """A helical arc (see :func:`arc_points`) at ``speed_m_s``; see :func:`plan`."""
    pts = arc_points(start_m, end_m, spacing_m, center_xy_m=center_xy_m, clockwise=clockwise)
    return plan(pts, speed_m_s, **kwargs)


def paper_line(**kwargs: Any) -> Trajectory:
    """The Fig. 8 line A(-110, -64, -270) -> B(110, 64, -295) mm at 32 mm/s."""
    return line(PAPER_LINE_START_M, PAPER_LINE_END_M, PAPER_LINE_SPEED_M_S, **kwargs)


def paper_arc(**kwargs: Any) -> Trajectory:
    """The Fig. 8 arc, in our reading (module docstring), at 45 mm/s."""
    return arc(PAPER_ARC_START_M, PAPER_ARC_END_M, PAPER_ARC_SPEED_M_S, **kwargs)


__all__ = [
    "Trajectory",
    "UnreachableError",
    "arc",
    "arc_points",
    "line",
    "line_points",
    "paper_arc",
    "paper_line",
    "plan",
]
