"""Go to a local north/east position with MANUAL_CONTROL surge/sway (pure).

While ALT_HOLD holds depth and heading, a cascade on LOCAL_POSITION_NED (the DVL's) steers:
the position error gives a wanted ground velocity (P, at most ``max_speed_m_s``), and a PI on the
velocity error gives the thrust request. The integral learns the push of the current; ArduSub
maps the stick to thrust, not speed, so this is what holds station in a current. The request is
rotated into the body frame as MANUAL_CONTROL x (forward) / y (right), -1000..1000.

The request is a force, but a thruster's force grows with the square of its command (the T200,
ArduPilot's SIM_Submarine, the twin): near the small push that holds station in a weak current
the loop's gain is a few per cent of its design and it hunts for the balance in a ~11 s cycle
of +-20 mm (docs/sim-vehicle.md). ``thrust_expo`` > 1 inverts that curve (stick =
force ^ (1/expo)) so the gains mean the same at every push: 2 cut the twin's wander four-fold,
but the firmware's hover got worse with it, so the default (1) leaves the stick linear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class GotoGains:
    kp_per_s: float = 0.6  # wanted speed (m/s) per metre of error
    max_speed_m_s: float = 0.4
    kv_per_m_s: float = 1500.0  # MANUAL_CONTROL units per m/s of velocity error
    ki_per_m: float = 1000.0  # per metre of integrated velocity error
    i_limit: float = 900.0
    max_axis: int = 1000  # |(x, y)| limit
    slow_m_s: float = 0.1  # "arrived" also needs the speed below this
    settle_s: float = 1.0
    thrust_expo: float = 1.0  # > 1: invert a thrust ~ |command| ^ expo (1: the stick is linear)


DEFAULT_GAINS = GotoGains()


class GotoController:
    def __init__(
        self, north_m: float, east_m: float, tolerance_m: float, gains: GotoGains = DEFAULT_GAINS
    ) -> None:
        self.target = (north_m, east_m)
        self.tolerance_m = tolerance_m
        self.gains = gains
        self._integral = [0.0, 0.0]
        self._inside_since: float | None = None

    def error(self, north_m: float, east_m: float) -> tuple[float, float]:
        return self.target[0] - north_m, self.target[1] - east_m

    def distance(self, north_m: float, east_m: float) -> float:
        return math.hypot(*self.error(north_m, east_m))

    def step(
        self,
        position_ne: tuple[float, float],
        velocity_ne: tuple[float, float],
        yaw_rad: float,
        dt_s: float,
    ) -> tuple[int, int]:
        """MANUAL_CONTROL (x, y) for this position, ground velocity and heading."""
        g = self.gains
        en, ee = self.error(*position_ne)
        wn, we = _clamp_norm(g.kp_per_s * en, g.kp_per_s * ee, g.max_speed_m_s)
        dvn, dve = wn - velocity_ne[0], we - velocity_ne[1]
        pn, pe = g.kv_per_m_s * dvn, g.kv_per_m_s * dve
        un, ue = pn + self._integral[0], pe + self._integral[1]
        if dt_s > 0 and math.hypot(un, ue) < g.max_axis:  # no wind-up while saturated
            for i, dv in enumerate((dvn, dve)):
                self._integral[i] = max(
                    -g.i_limit, min(g.i_limit, self._integral[i] + g.ki_per_m * dv * dt_s)
                )
            un, ue = pn + self._integral[0], pe + self._integral[1]
        un, ue = _clamp_norm(un, ue, g.max_axis)
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        x = c * un + s * ue  # NED -> body (FRD): rotate by -yaw
        y = -s * un + c * ue
        return _axis(_stick(x, g.thrust_expo)), _axis(_stick(y, g.thrust_expo))

    def arrived(
        self, position_ne: tuple[float, float], velocity_ne: tuple[float, float], now: float
    ) -> bool:
        """Within tolerance and slow for the settle time."""
        inside = (
            self.distance(*position_ne) <= self.tolerance_m
            and math.hypot(*velocity_ne) <= self.gains.slow_m_s
        )
        if not inside:
            self._inside_since = None
            return False
        if self._inside_since is None:
            self._inside_since = now
        return now - self._inside_since >= self.gains.settle_s


def _clamp_norm(a: float, b: float, limit: float) -> tuple[float, float]:
    norm = math.hypot(a, b)
    return (a * limit / norm, b * limit / norm) if norm > limit else (a, b)


def _stick(force: float, expo: float) -> float:
    """The stick (-1000..1000) whose thrust is ``force`` on the same scale."""
    return math.copysign(1000.0 * (min(abs(force), 1000.0) / 1000.0) ** (1.0 / expo), force)


def _axis(value: float) -> int:
    return int(max(-1000, min(1000, round(value))))
