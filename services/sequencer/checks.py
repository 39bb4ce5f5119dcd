"""Argument checks shared by the mission API and ``seapick mission check`` (pure).

Each check returns the cleaned value or raises ``MissionError`` with a sentence naming what is
wrong, so a bad call fails the same way before a dive (check) and during it (run).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

from services.sequencer.search import PATTERNS, Area
from services.sequencer.tracker import Target
from shared.kinematics import UnreachableError, inverse
from shared.messages.mission import SPECIES


class MissionError(RuntimeError):
    """A mission step that cannot be done; the message says why."""


def number(
    value: Any, name: str, lo: float | None = None, hi: float | None = None, unit: str = ""
) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise MissionError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise MissionError(f"{name} must be finite, got {value!r}")
    u = f" {unit}" if unit else ""
    if lo is not None and value < lo:
        raise MissionError(f"{name} {value:g}{u} is below the minimum {lo:g}{u}")
    if hi is not None and value > hi:
        raise MissionError(f"{name} {value:g}{u} is beyond the limit {hi:g}{u}")
    return value


def depth(value: Any, max_depth_m: float, name: str = "depth") -> float:
    return number(value, name, 0.0, max_depth_m, "m")


def altitude(value: Any, name: str = "altitude") -> float:
    return number(value, name, 0.1, 50.0, "m")


def timeout(value: Any, name: str = "timeout") -> float:
    return number(value, name, 0.01, 24 * 3600.0, "s")


def species(value: Any) -> frozenset[str]:
    """A non-empty set of known species names."""
    if isinstance(value, str):
        value = {value}
    if not isinstance(value, Iterable):
        raise MissionError(f"species must be a set of names, got {value!r}")
    names = frozenset(value)
    if not names:
        raise MissionError(f"species is empty: name at least one of {', '.join(SPECIES)}")
    unknown = sorted(n for n in names if n not in SPECIES)
    if unknown:
        raise MissionError(
            f"unknown species {', '.join(map(repr, unknown))} (known: {', '.join(SPECIES)})"
        )
    return names


def pattern(value: Any) -> str:
    if value not in PATTERNS:
        raise MissionError(f"unknown search pattern {value!r} (known: {', '.join(PATTERNS)})")
    return value


def arm_point(value: Any, geometry: Any = None) -> tuple[float, float, float]:
    """A point in the arm_mount frame (m) the arm can reach."""
    try:
        p = np.asarray(value, float).reshape(3)
    except (TypeError, ValueError):
        raise MissionError(f"arm point must be (x, y, z) in m, got {value!r}") from None
    if not np.isfinite(p).all():
        raise MissionError(f"arm point must be finite, got {value!r}")
    try:
        inverse(p, geometry)
    except UnreachableError as exc:
        near = ", ".join(f"{v:.3f}" for v in exc.nearest)
        raise MissionError(
            f"arm point ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m is unreachable "
            f"({exc.limit}); nearest reachable ({near}) m"
        ) from None
    return float(p[0]), float(p[1]), float(p[2])


def trajectory(
    kind: Any, points_m: Any, speed_m_s: Any, geometry: Any = None
) -> tuple[str, list[list[float]], float]:
    """``rov.arm.trajectory``'s kind, its points in arm_mount (m, each reachable) and speed."""
    if kind not in ("line", "arc", "polyline"):
        raise MissionError(f"trajectory kind must be line, arc or polyline, got {kind!r}")
    points = [list(arm_point(p, geometry)) for p in points_m]
    return kind, points, number(speed_m_s, "speed", 1e-4, 1.0, "m/s")


def grip(action: Any) -> str:
    if action not in ("open", "close"):
        raise MissionError(f"grip takes 'open' or 'close', got {action!r}")
    return action


# -- the vehicle (rov.vehicle) ----------------------------------------------------------------
def mode(value: Any) -> str:
    """An autopilot mode name (the vehicle service knows which exist)."""
    if not isinstance(value, str) or not value:
        raise MissionError(f"set_mode: a mode name, got {value!r}")
    return value


def heading(value: Any) -> float:
    return number(value, "heading", -10.0, 10.0, "rad")


def north_east(north_m: Any, east_m: Any) -> tuple[float, float]:
    """A local NED position (m) for a goto."""
    return number(north_m, "north", -1e4, 1e4, "m"), number(east_m, "east", -1e4, 1e4, "m")


def move(x: Any, y: Any, z: Any, r: Any, duration_s: Any) -> tuple[int, int, int, int, float]:
    """MANUAL_CONTROL axes (x, y, r: -1000..1000; z: 0..1000) and how long to apply them."""
    axes = [
        int(number(v, f"move {name}", lo, 1000))
        for name, v, lo in (("x", x, -1000), ("y", y, -1000), ("z", z, 0), ("r", r, -1000))
    ]
    return axes[0], axes[1], axes[2], axes[3], number(duration_s, "move duration", 0.01, 600.0, "s")


# -- the high-level steps (rov) ---------------------------------------------------------------
def wait(value: Any) -> float:
    return number(value, "wait", 0.0, 24 * 3600.0, "s")


def area(length_m: Any, width_m: Any, center: Any = (0.0, 0.0), heading_deg: Any = 0.0) -> Area:
    """``rov.patch``: a rectangle on the seabed, sides (m), centre (NED, m), heading (deg)."""
    try:
        return Area(
            float(length_m),
            float(width_m),
            (float(center[0]), float(center[1])),
            math.radians(float(heading_deg)),
        )
    except (TypeError, ValueError, IndexError) as exc:
        raise MissionError(f"patch: {exc}") from None


def dive_target(to_altitude: Any, to_depth: Any, max_depth_m: float) -> float:
    """``rov.dive``'s one target: a depth (m) when ``to_depth`` is given, else an altitude."""
    if (to_altitude is None) == (to_depth is None):
        raise MissionError("dive: give exactly one of to_altitude or to_depth")
    if to_depth is not None:
        return depth(to_depth, max_depth_m, "dive depth")
    return altitude(to_altitude, "dive altitude")


def search(
    where: Any, kind: Any, wanted: Any, altitude_m: Any
) -> tuple[Area | None, str, frozenset[str], float | None]:
    """``rov.search``'s area (None: the default patch), pattern, species and altitude."""
    kind = pattern(kind)
    names = species(wanted)
    if altitude_m is not None:
        altitude_m = altitude(altitude_m, "search altitude")
    if where is not None and not isinstance(where, Area):
        raise MissionError(f"search area must be rov.patch(...), got {where!r}")
    return where, kind, names, altitude_m


def target(value: Any) -> Target:
    if not isinstance(value, Target):
        raise MissionError(f"pick takes a target from rov.search, got {value!r}")
    return value


def retries(value: Any, default: int) -> int:
    """How many times a failed grasp is retried (``default`` when not given)."""
    return int(number(default if value is None else value, "retries", 0, 10))


def place(where: Any) -> str:
    if where != "basket":
        raise MissionError(f"place: only 'basket' is known, got {where!r}")
    return where
