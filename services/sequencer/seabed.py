"""The seabed under the vehicle, for the mission API (a mixin of ``Rov``): the vehicle
service's altitude and seabed depth (vehicle/telemetry), and holding a height above it.

The vehicle service owns both estimates. Below the rangefinder's minimum range (a Ping's is
0.3 m, as when the vehicle settles to pick) its telemetry has no altitude; the mission then
uses the last ``seabed_depth_m`` the vehicle published (recent and near) less the depth now.
"""

from __future__ import annotations

import math
from typing import Any

from services.sequencer.checks import MissionError
from shared.messages import VehicleTelemetry

RANGE_MIN_M = 0.45  # hold altitudes below this as depths: a Ping's minimum range is 0.3 m
SEABED_MEMORY_S = 120.0
SEABED_MEMORY_M = 3.0


class Seabed:
    """``altitude_m``, ``seabed_depth_m``, ``hold_altitude`` (needs ``telemetry``, ``clock``,
    ``vehicle``, ``settings``, ``position_ne``)."""

    telemetry: VehicleTelemetry | None
    clock: Any
    vehicle: Any
    settings: Any
    _depth_target: float | None = None
    _seabed: tuple[float, float, tuple[float, float]] | None = None

    def position_ne(self) -> tuple[float, float]:  # pragma: no cover - Rov's
        raise NotImplementedError

    @property
    def depth_m(self) -> float | None:
        return self.telemetry.depth_m if self.telemetry else None

    def _remember_seabed(self, msg: VehicleTelemetry) -> None:
        """Keep the vehicle's newest seabed depth, with when and where it was published."""
        if msg.altitude_valid and msg.seabed_depth_m is not None:
            self._seabed = (msg.seabed_depth_m, self.clock.now(), self.position_ne())

    @property
    def altitude_m(self) -> float | None:
        """Height above the seabed: the rangefinder's, or — below its minimum range, as when
        the vehicle settles to pick — the last seabed depth it measured less the depth now."""
        t = self.telemetry
        if t is None:
            return None
        if t.altitude_valid and t.altitude_m is not None:
            return t.altitude_m
        seabed = self.seabed_depth_m
        return None if seabed is None or t.depth_m is None else seabed - t.depth_m

    @property
    def seabed_depth_m(self) -> float | None:
        """The last seabed depth the rangefinder gave, if recent and near (else None)."""
        if self._seabed is None:
            return None
        depth, at_s, ne = self._seabed
        near = math.dist(ne, self.position_ne()) <= SEABED_MEMORY_M
        return depth if near and self.clock.now() - at_s <= SEABED_MEMORY_S else None

    async def hold_altitude(
        self,
        altitude_m: float,
        wait: bool = True,
        tolerance_m: float = 0.08,
        timeout_s: float = 60.0,
    ) -> None:
        """Hold a height above the seabed: with the rangefinder while it is in range, else as
        a depth below the last seabed depth it measured."""
        t = self.telemetry
        seabed = self.seabed_depth_m
        ranged = t is not None and t.altitude_valid and altitude_m >= RANGE_MIN_M
        if ranged or seabed is None:
            try:
                await self.vehicle.hold_altitude(
                    altitude_m, wait=wait, tolerance_m=tolerance_m, timeout_s=timeout_s
                )
                return
            except MissionError:
                seabed = self.seabed_depth_m
                if seabed is None:
                    raise  # no rangefinder now and no seabed depth remembered
        await self.vehicle.hold_depth(
            max(seabed - altitude_m, 0.0), wait=wait, tolerance_m=tolerance_m, timeout_s=timeout_s
        )
        if altitude_m >= RANGE_MIN_M and wait and self.telemetry and self.telemetry.altitude_valid:
            await self.vehicle.hold_altitude(altitude_m, wait=False)

    async def _descend_to_altitude(self, altitude_m: float, limit_s: float) -> None:
        # Sink in steps until the rangefinder sees the seabed, then hold the altitude.
        while self.altitude_m is None:
            depth = (self.depth_m or 0.0) + 2.0
            if depth > self.settings.max_depth_m:
                raise MissionError(
                    f"no seabed seen down to the depth limit {self.settings.max_depth_m:g} m"
                )
            self._depth_target = depth
            await self.vehicle.hold_depth(depth, wait=True, tolerance_m=0.3, timeout_s=limit_s)
        await self.hold_altitude(altitude_m, wait=True, tolerance_m=0.08, timeout_s=limit_s)
        self._depth_target = None
