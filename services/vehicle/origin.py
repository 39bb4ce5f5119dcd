"""The EKF origin, as a GCS sets it for a vehicle without GPS (ArduPilot #20991: no origin, no
LOCAL_POSITION_NED, and GUIDED/POSHOLD refuse). On connect the origin is asked for
(MAV_CMD_REQUEST_MESSAGE GPS_GLOBAL_ORIGIN; an autopilot with one answers it); if none has come
``wait_s`` later, SET_GPS_GLOBAL_ORIGIN is sent, again every ``retry_s`` (an EKF still starting
ignores it) until the autopilot reports its origin. Pure."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Step = Literal["request", "set"]
RETRY_S = 2.0


@dataclass
class EkfOrigin:
    enabled: bool = True
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    wait_s: float = 3.0
    retry_s: float = RETRY_S
    known: bool = False
    sets: int = 0  # SET_GPS_GLOBAL_ORIGINs sent
    reported: tuple[float, float, float] | None = None  # the autopilot's (lat, lon, alt m)
    _since: float | None = None
    _next: float = 0.0

    def restart(self, now: float) -> None:
        """A (re)connect or a rebooted autopilot: find out again."""
        self.known, self.reported = False, None
        self._since, self._next = now, now

    def on_origin(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        self.known, self.reported = True, (lat_deg, lon_deg, alt_m)

    def due(self, now: float) -> list[Step]:
        if not self.enabled or self.known or self._since is None or now < self._next:
            return []
        self._next = now + self.retry_s
        if now - self._since < self.wait_s:
            return ["request"]
        self.sets += 1
        return ["set", "request"]
