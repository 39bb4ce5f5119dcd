"""Search patterns over a seabed patch (pure): waypoints in local NED, or timed legs when the
vehicle has no local position (no DVL).

A lawnmower flies parallel legs along the patch's long axis, ``spacing_m`` apart (the top
camera's swath on the seabed less an overlap), starting at the corner nearest the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PATTERNS = ("lawnmower",)


@dataclass(frozen=True)
class Area:
    """A rectangle on the seabed: centre (NED, m), size (m) and the heading of its length."""

    length_m: float
    width_m: float
    center_ned_m: tuple[float, float] = (0.0, 0.0)
    heading_rad: float = 0.0  # direction of the length axis, clockwise from north

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1000.0):
                raise ValueError(f"area {name} must be in (0, 1000] m, got {value!r}")
        if not all(math.isfinite(v) for v in (*self.center_ned_m, self.heading_rad)):
            raise ValueError("area centre and heading must be finite")

    def contains(self, north_m: float, east_m: float, margin_m: float = 0.0) -> bool:
        along, across = self._local(north_m, east_m)
        return (
            abs(along) <= self.length_m / 2 + margin_m
            and abs(across) <= self.width_m / 2 + margin_m
        )

    def _local(self, north_m: float, east_m: float) -> tuple[float, float]:
        dn, de = north_m - self.center_ned_m[0], east_m - self.center_ned_m[1]
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return dn * c + de * s, -dn * s + de * c


def swath_m(altitude_m: float, hfov_rad: float, camera_height_m: float = 0.0) -> float:
    """Width of seabed the top camera sees across track from ``altitude_m``."""
    return 2.0 * (altitude_m + camera_height_m) * math.tan(hfov_rad / 2.0)


def lawnmower(
    area: Area, spacing_m: float, start_ned_m: tuple[float, float] | None = None
) -> np.ndarray:
    """Waypoints (N, 2) north/east: legs along the length, ``spacing_m`` apart across it.

    The outer legs run ``spacing_m / 2`` inside the edges so the swaths cover the patch.
    """
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ValueError(f"lane spacing must be > 0 m, got {spacing_m!r}")
    lanes = max(1, math.ceil(area.width_m / spacing_m - 1e-9))
    step = area.width_m / lanes
    across = -area.width_m / 2 + step * (np.arange(lanes) + 0.5)
    half = area.length_m / 2
    along = np.empty(2 * lanes)
    along[0::2], along[1::2] = -half, half
    along[2::4], along[3::4] = half, -half  # boustrophedon: every other lane reversed
    local = np.column_stack([along, np.repeat(across, 2)])
    if start_ned_m is not None:  # start at the corner nearest the vehicle
        best = min(
            (_to_ned(area, local * (fa, fc)) for fa in (1, -1) for fc in (1, -1)),
            key=lambda p: math.dist(p[0], start_ned_m),
        )
        return best
    return _to_ned(area, local)


def _to_ned(area: Area, local: np.ndarray) -> np.ndarray:
    c, s = math.cos(area.heading_rad), math.sin(area.heading_rad)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(area.center_ned_m)


@dataclass(frozen=True)
class TimedLeg:
    """Without a DVL: hold ``heading_rad`` and surge at ``speed_m_s`` for ``duration_s``."""

    heading_rad: float
    duration_s: float
    distance_m: float


def timed_legs(waypoints: np.ndarray, speed_m_s: float) -> list[TimedLeg]:
    """The waypoint path as heading/duration legs, dead-reckoned from the first waypoint."""
    if not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
        raise ValueError(f"search speed must be > 0 m/s, got {speed_m_s!r}")
    legs = []
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        dn, de = float(b[0] - a[0]), float(b[1] - a[1])
        dist = math.hypot(dn, de)
        if dist > 1e-6:
            heading = math.atan2(de, dn) % (2 * math.pi)
            legs.append(TimedLeg(heading, dist / speed_m_s, dist))
    return legs


def path_length_m(waypoints: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(waypoints, float), axis=0), axis=1).sum())
