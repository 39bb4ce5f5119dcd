"""What the mission keeps track of as it goes (pure): the basket's contents, and the distance,
deepest depth and — without a DVL — dead-reckoned position of the vehicle."""

from __future__ import annotations

import math

from shared.messages import VehicleTelemetry


class Basket:
    """The collecting basket: ``count``, ``capacity``, ``full``, ``species`` (counts)."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.species: dict[str, int] = {}

    @property
    def count(self) -> int:
        return sum(self.species.values())

    @property
    def full(self) -> bool:
        return self.count >= self.capacity

    def add(self, species: str) -> None:
        self.species[species] = self.species.get(species, 0) + 1


class Odometry:
    """Distance, deepest depth and (without a DVL) the dead-reckoned position."""

    def __init__(self) -> None:
        self.distance_m = 0.0
        self.max_depth_m = 0.0
        self.dead_reckoned_ne = (0.0, 0.0)
        self._last: tuple[float, float, float] | None = None

    def on_telemetry(self, t: VehicleTelemetry) -> None:
        if t.depth_m is not None:
            self.max_depth_m = max(self.max_depth_m, t.depth_m)
        if t.local_position_valid and t.position_ned_m is not None:
            p = t.position_ned_m
            if self._last is not None:
                step = math.dist(p, self._last)
                if step < 2.0:  # a DVL reset is not distance travelled
                    self.distance_m += step
            self._last = p

    def dead_reckon(self, heading_rad: float, distance_m: float) -> None:
        n, e = self.dead_reckoned_ne
        self.dead_reckoned_ne = (
            n + distance_m * math.cos(heading_rad),
            e + distance_m * math.sin(heading_rad),
        )
        if self._last is None:
            self.distance_m += abs(distance_m)
