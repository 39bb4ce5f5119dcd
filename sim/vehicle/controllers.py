"""The simulated autopilot's controllers (pure): depth, heading and horizontal position.

They follow the shape of ArduSub's (AC_PosControl, AC_AttitudeControl_Sub) without copying
them: a position P stage giving a rate target, then a PI stage on the rate giving a normalised
output (-1..1). Gains come from the parameter store at each update, so a PARAM_SET takes effect
at once. Depth is handled as altitude ``up`` (metres, negative underwater) like ArduSub.
"""

from __future__ import annotations

import math

# ArduSub's depth target never runs further than this from the vehicle: one far
# SET_POSITION_TARGET_GLOBAL_INT moves it ~1.1 m and stops (seen on SITL), so a GCS streams it.
DEPTH_LEASH_M = 1.1


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def wrap_pi(angle: float) -> float:
    return math.remainder(angle, math.tau)


class DepthController:
    """Holds ``target_up_m`` (altitude, negative below the surface)."""

    def __init__(self) -> None:
        self.target_up_m = 0.0
        self.rate_target_m_s = 0.0
        self.integrator = 0.0

    def relax(self, up_m: float) -> None:
        """Follow the vehicle (disarmed, or entering a depth mode): target = here."""
        self.target_up_m = up_m
        self.rate_target_m_s = 0.0
        self.integrator = 0.0

    def set_target(self, up_m: float) -> None:
        self.target_up_m = up_m

    def move_target(self, climb_m_s: float, dt: float) -> None:
        self.target_up_m += climb_m_s * dt

    def update(
        self,
        up_m: float,
        climb_m_s: float,
        dt: float,
        p_pos: float,
        p_vel: float,
        i_vel: float,
        speed_up_m_s: float,
        speed_down_m_s: float,
        accel_m_s2: float,
    ) -> float:
        """The throttle (-1 full down .. 1 full up) for this step."""
        self.target_up_m = clamp(self.target_up_m, up_m - DEPTH_LEASH_M, up_m + DEPTH_LEASH_M)
        wanted = clamp(p_pos * (self.target_up_m - up_m), -speed_down_m_s, speed_up_m_s)
        step = accel_m_s2 * dt  # the rate target ramps, so a new target starts smoothly
        self.rate_target_m_s = clamp(
            wanted, self.rate_target_m_s - step, self.rate_target_m_s + step
        )
        error = self.rate_target_m_s - climb_m_s
        self.integrator = clamp(self.integrator + i_vel * error * dt, -0.5, 0.5)
        return clamp(p_vel * error + self.integrator, -1.0, 1.0)


class HeadingController:
    """Holds ``target_rad`` or follows a yaw-rate demand; output is the yaw command -1..1."""

    def __init__(self) -> None:
        self.target_rad = 0.0
        self.integrator = 0.0

    def relax(self, yaw_rad: float) -> None:
        self.target_rad = yaw_rad
        self.integrator = 0.0

    def hold(
        self,
        yaw_rad: float,
        yaw_rate: float,
        dt: float,
        p_ang: float,
        p_rate: float,
        i_rate: float,
        max_rate: float,
    ) -> float:
        rate = clamp(p_ang * wrap_pi(self.target_rad - yaw_rad), -max_rate, max_rate)
        return self.rate(rate, yaw_rate, dt, p_rate, i_rate)

    def rate(
        self, rate_target: float, yaw_rate: float, dt: float, p_rate: float, i_rate: float
    ) -> float:
        error = rate_target - yaw_rate
        self.integrator = clamp(self.integrator + i_rate * error * dt, -0.3, 0.3)
        return clamp(p_rate * error + self.integrator, -1.0, 1.0)


class PositionController:
    """Holds a horizontal NED point (POSHOLD, GUIDED); outputs body forward/lateral -1..1."""

    def __init__(self) -> None:
        self.target_ne = (0.0, 0.0)
        self.integrator = [0.0, 0.0]

    def relax(self, north_m: float, east_m: float) -> None:
        self.target_ne = (north_m, east_m)
        self.integrator = [0.0, 0.0]

    def update(
        self,
        north_m: float,
        east_m: float,
        vel_ne: tuple[float, float],
        yaw_rad: float,
        dt: float,
        p_pos: float,
        p_vel: float,
        i_vel: float,
        max_speed_m_s: float,
    ) -> tuple[float, float]:
        en, ee = self.target_ne[0] - north_m, self.target_ne[1] - east_m
        vn, ve = p_pos * en, p_pos * ee
        speed = math.hypot(vn, ve)
        if speed > max_speed_m_s:
            vn, ve = vn * max_speed_m_s / speed, ve * max_speed_m_s / speed
        out = []
        for axis, (want, have) in enumerate(((vn, vel_ne[0]), (ve, vel_ne[1]))):
            error = want - have
            self.integrator[axis] = clamp(self.integrator[axis] + i_vel * error * dt, -0.3, 0.3)
            out.append(p_vel * error + self.integrator[axis])
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        forward = c * out[0] + s * out[1]
        lateral = -s * out[0] + c * out[1]
        return clamp(forward, -1.0, 1.0), clamp(lateral, -1.0, 1.0)
