"""Argument checks shared by the mission API and ``seapick mission check`` (pure).

Each check returns the cleaned value or raises ``MissionError`` with a sentence naming what is
wrong, so a bad call fails the same way before a dive (check) and during it (run).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from services.sequencer.search import PATTERNS
from shared.kinematics import UnreachableError, inverse
from shared.messages.mission import SPECIES


class MissionError(RuntimeError):
    """A mission step that cannot be done; the message says why."""


def number(
    value: Any, name: str, lo: float | None = None, hi: float | None = None, unit: str = ""
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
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
