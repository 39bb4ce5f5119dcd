"""Depth and heading holds: the targets the service streams, and when a target is reached.

ArduSub obeys one depth target only about a metre (seen on SITL), and drops an attitude target
5 s after the last one, so both are re-sent at a steady rate while held. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from services.vehicle.state import wrap_pi


class Periodic:
    """Due every ``period_s`` from the first call (late ticks do not burst)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_t = -math.inf

    def due(self, now: float) -> bool:
        if now < self.next_t:
            return False
        late = now - self.next_t
        self.next_t = self.next_t + self.period_s if late < self.period_s else now + self.period_s
        return True

    def reset(self) -> None:
        self.next_t = -math.inf


class Settle:
    """Reached once the error stays within ``tolerance`` for ``settle_s``."""

    def __init__(self, tolerance: float, settle_s: float) -> None:
        self.tolerance, self.settle_s = tolerance, settle_s
        self.since: float | None = None

    def update(self, error: float | None, now: float) -> bool:
        if error is None or abs(error) > self.tolerance:
            self.since = None
            return False
        if self.since is None:
            self.since = now
        return now - self.since >= self.settle_s


@dataclass
class DepthHold:
    """A depth target, or a height above the seabed that moves the depth target with it.

    For an altitude hold the seabed depth (depth + range) is low-passed with ``seabed_tau_s``
    and the depth target is ``seabed - altitude``, kept within ``0..max_depth_m``.
    """

    depth_m: float
    max_depth_m: float
    altitude_m: float | None = None
    seabed_m: float | None = None
    seabed_tau_s: float = 2.0
    _last_t: float | None = None

    @classmethod
    def at_altitude(
        cls, altitude_m: float, seabed_m: float, max_depth_m: float, tau_s: float = 2.0
    ) -> DepthHold:
        hold = cls(0.0, max_depth_m, altitude_m, seabed_m, tau_s)
        hold.depth_m = hold._target()
        return hold

    def _target(self) -> float:
        assert self.altitude_m is not None and self.seabed_m is not None
        return min(max(self.seabed_m - self.altitude_m, 0.0), self.max_depth_m)

    def observe_seabed(self, seabed_m: float | None, now: float) -> None:
        if self.altitude_m is None or seabed_m is None:
            return
        dt = 0.0 if self._last_t is None else max(0.0, now - self._last_t)
        self._last_t = now
        alpha = 1.0 - math.exp(-dt / self.seabed_tau_s) if self.seabed_tau_s > 0 else 1.0
        self.seabed_m = (
            seabed_m
            if self.seabed_m is None
            else self.seabed_m + alpha * (seabed_m - self.seabed_m)
        )
        self.depth_m = self._target()

    def error(self, depth_m: float | None, altitude_m: float | None) -> float | None:
        """How far from the target: in altitude for an altitude hold, else in depth."""
        if self.altitude_m is not None:
            return None if altitude_m is None else altitude_m - self.altitude_m
        return None if depth_m is None else depth_m - self.depth_m


@dataclass
class HeadingHold:
    heading_rad: float

    def error(self, heading_rad: float | None) -> float | None:
        return None if heading_rad is None else wrap_pi(heading_rad - self.heading_rad)
