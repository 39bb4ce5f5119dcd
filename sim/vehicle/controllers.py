"""The simulated autopilot's controllers (pure): depth, heading and horizontal position.

They follow the shape of ArduSub's (AC_PosControl, AC_AttitudeControl_Sub) without copying
them: a position P stage giving a rate target, then a PI stage on the rate giving a normalised
output (-1..1). Gains come from the parameter store at each update, so a PARAM_SET takes effect
at once. Depth is handled as altitude ``up`` (metres, negative underwater) like ArduSub.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def wrap_pi(angle: float) -> float:
    return math.remainder(angle, math.tau)


def sqrt_controller(error: float, p: float, accel: float) -> float:
    """ArduPilot's sqrt_controller (AP_Math/control.cpp): a P gain near the target, and beyond
    ``accel / p^2`` the rate from which ``accel`` still stops in time."""
    if accel <= 0.0:
        return p * error
    if p <= 0.0:
        return math.copysign(math.sqrt(2.0 * accel * abs(error)), error)
    linear_dist = accel / (p * p)
    if abs(error) <= linear_dist:
        return p * error
    return math.copysign(math.sqrt(2.0 * accel * (abs(error) - linear_dist / 2.0)), error)


def leash_m(speed: float, p: float, accel: float) -> float:
    """ArduPilot's inv_sqrt_controller: the position error at which the sqrt controller asks
    for ``speed``. AC_PosControl limits the error to it, so a far depth target only moves the
    target this far ahead of the vehicle (1.11 m with SITL's PSC_POSZ_P 3, PILOT_SPEED_UP 200,
    PILOT_ACCEL_Z 200: one SET_POSITION_TARGET_GLOBAL_INT moves ~1.1 m and stops)."""
    if p <= 0.0:
        return speed * speed / (2.0 * accel) if accel > 0.0 else math.inf
    if accel <= 0.0 or speed <= accel / p:
        return speed / p
    return accel / (p * p) / 2.0 + speed * speed / (2.0 * accel)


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
        below = leash_m(speed_down_m_s, p_pos, accel_m_s2)
        above = leash_m(speed_up_m_s, p_pos, accel_m_s2)
        self.target_up_m = clamp(self.target_up_m, up_m - below, up_m + above)
        error = self.target_up_m - up_m
        wanted = clamp(sqrt_controller(error, p_pos, accel_m_s2), -speed_down_m_s, speed_up_m_s)
        step = accel_m_s2 * dt  # the rate target ramps, so a new target starts smoothly
        self.rate_target_m_s = clamp(
            wanted, self.rate_target_m_s - step, self.rate_target_m_s + step
        )
        error = self.rate_target_m_s - climb_m_s
        self.integrator = clamp(self.integrator + i_vel * error * dt, -0.5, 0.5)
        return clamp(p_vel * error + self.integrator, -1.0, 1.0)


# AC_ATTITUDE_ACCEL_Y_CONTROLLER_MIN/MAX_RADSS
_YAW_CONTROLLER_ACCEL = (math.radians(10.0), math.radians(120.0))


@dataclass(frozen=True)
class YawGains:
    """ArduSub's yaw attitude controller (AC_AttitudeControl_Sub), its parameters in SI."""

    angle_p: float  # ATC_ANG_YAW_P, 1/s
    rate_p: float  # ATC_RAT_YAW_P, output per rad/s
    rate_i: float  # ATC_RAT_YAW_I
    rate_imax: float  # ATC_RAT_YAW_IMAX, output
    slew_rad_s: float  # ATC_SLEW_YAW, the shaped target's rate limit
    accel_rad_s2: float  # ATC_ACCEL_Y_MAX
    input_tc_s: float  # ATC_INPUT_TC
    target_filter_hz: float  # ATC_RAT_YAW_FLTT, low-pass on the rate target
    rate_max_rad_s: float  # ATC_RATE_Y_MAX, pilot and ACRO rate limit


class HeadingController:
    """Holds ``target_rad`` or follows a yaw-rate demand; output is the yaw command -1..1.

    Holding is ArduPilot's shape: a target heading that moves towards ``target_rad`` at no more
    than the slew rate (input shaping with ATC_INPUT_TC and the yaw acceleration limit), a rate
    target of that motion plus the angle P on the error to it, and a PI on the yaw rate."""

    def __init__(self) -> None:
        self.target_rad = 0.0
        self.integrator = 0.0
        self._shaped: list[float] | None = None  # [heading, rate] of the shaped target
        self._filtered_rate = 0.0

    def relax(self, yaw_rad: float) -> None:
        self.target_rad = yaw_rad
        self.integrator = 0.0
        self._shaped = None

    def hold(self, yaw_rad: float, yaw_rate: float, dt: float, g: YawGains) -> float:
        """Turn to and hold ``target_rad``."""
        shaped = self._start(yaw_rad, yaw_rate)
        error = wrap_pi(self.target_rad - shaped[0])
        wanted = sqrt_controller(error, 1.0 / max(g.input_tc_s, 0.01), g.accel_rad_s2)
        rate = self._ramp(wanted, dt, g)
        return self._track(clamp(rate, -g.slew_rad_s, g.slew_rad_s), yaw_rad, yaw_rate, dt, g)

    def rate(self, rate_target: float, yaw_rad: float, yaw_rate: float, dt: float, g: YawGains):
        """Turn at ``rate_target`` (rad/s): the target heading advances at that rate."""
        self._start(yaw_rad, yaw_rate)
        rate = self._ramp(clamp(rate_target, -g.rate_max_rad_s, g.rate_max_rad_s), dt, g)
        return self._track(rate, yaw_rad, yaw_rate, dt, g)

    def _start(self, yaw_rad: float, yaw_rate: float) -> list[float]:
        if self._shaped is None:
            self._shaped = [yaw_rad, yaw_rate]
            self._filtered_rate = yaw_rate
        return self._shaped

    def _ramp(self, wanted: float, dt: float, g: YawGains) -> float:
        """The shaped target's rate, moved towards ``wanted`` within the acceleration limit."""
        assert self._shaped is not None
        step = g.accel_rad_s2 * dt
        return clamp(wanted, self._shaped[1] - step, self._shaped[1] + step)

    def _track(self, rate: float, yaw_rad: float, yaw_rate: float, dt: float, g: YawGains):
        """Advance the shaped target at ``rate``; the rate target is that rate plus the angle
        P on the error to it (AC_AttitudeControl), low-passed, then a PI on the yaw rate."""
        shaped = self._shaped
        assert shaped is not None
        shaped[1] = rate
        shaped[0] = wrap_pi(shaped[0] + rate * dt)
        # AC_AttitudeControl: the error's acceleration limit is held within 10..120 deg/s/s
        limit = clamp(g.accel_rad_s2 / 2, _YAW_CONTROLLER_ACCEL[0], _YAW_CONTROLLER_ACCEL[1])
        target = rate + sqrt_controller(wrap_pi(shaped[0] - yaw_rad), g.angle_p, limit)
        if g.target_filter_hz > 0:
            alpha = dt / (dt + 1.0 / (math.tau * g.target_filter_hz))
            self._filtered_rate += (target - self._filtered_rate) * alpha
        else:
            self._filtered_rate = target
        error = self._filtered_rate - yaw_rate
        self.integrator = clamp(self.integrator + g.rate_i * error * dt, -g.rate_imax, g.rate_imax)
        return clamp(g.rate_p * error + self.integrator, -1.0, 1.0)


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
