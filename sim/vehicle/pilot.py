"""Pilot input and motor mixing of the simulated ArduSub (pure).

MANUAL_CONTROL becomes six RC channel overrides exactly as ArduSub's ``joystick.cpp`` maps
them (x, y, r scaled by 0.4 x gain, z by 0.8 x gain x JS_THR_GAIN around 1500 us, limited to
1100..1900 us); an override holds for RC_OVERRIDE_TIME, then the channels go neutral. The
mixer turns forward/lateral/yaw/throttle demands into the six motor outputs of the vectored
frame (yaw has priority over translation, like AP_Motors6DOF).
"""

from __future__ import annotations

from sim.vehicle.controllers import clamp

NEUTRAL_PWM = 1500
# ArduSub's RC channel roles (1-based): 1 pitch, 2 roll, 3 throttle, 4 yaw, 5 forward, 6 lateral
PITCH, ROLL, THROTTLE, YAW, FORWARD, LATERAL = range(6)


def joystick_gain(default: float, minimum: float, maximum: float, steps: float) -> float:
    """ArduSub's gain at boot (init_joystick)."""
    if steps <= 1 or minimum - 0.01 < default < maximum + 0.01:
        gain = clamp(default, minimum, maximum)
    else:
        gain = minimum + (steps // 2 - 1) * (maximum - minimum) / (steps - 1)
    return clamp(gain, 0.1, 1.0)


Sticks = tuple[float, float, float, float, float]  # forward, lateral, yaw, throttle, control_in


class RcInput:
    """The six RC channels as overridden by MANUAL_CONTROL (PWM, us)."""

    def __init__(self) -> None:
        self.pwm = [NEUTRAL_PWM] * 6
        self.override_t = -1e18
        self._sticks = NEUTRAL_STICKS

    def manual_control(
        self, x: int, y: int, z: int, r: int, gain: float, throttle_gain: float, t: float
    ) -> None:
        rpy = 0.4 * gain
        thr = 0.8 * gain * throttle_gain
        base = 1500 - 500 * thr

        def pwm(v: float) -> int:
            return int(clamp(v, 1100, 1900))

        self._set(
            [
                NEUTRAL_PWM,
                NEUTRAL_PWM,
                pwm(z * thr + base),
                pwm(r * rpy + 1500),
                pwm(x * rpy + 1500),
                pwm(y * rpy + 1500),
            ],
            t,
        )

    def rc_override(self, channels: list[int], t: float) -> None:
        """RC_CHANNELS_OVERRIDE: 0 or 65535 leaves a channel as it is (MAVLink's rule)."""
        pwm = list(self.pwm)
        for i, v in enumerate(channels[:6]):
            if 0 < v < 65535:
                pwm[i] = int(clamp(v, 1100, 1900))
        self._set(pwm, t)

    def _set(self, pwm: list[int], t: float) -> None:
        self.pwm, self.override_t = pwm, t
        self._sticks = sticks_of(pwm)

    def sticks(self, t: float, timeout_s: float) -> Sticks:
        """The pilot's demands now: neutral once the override is older than ``timeout_s``."""
        if timeout_s > 0 and t - self.override_t > timeout_s:
            return NEUTRAL_STICKS
        return self._sticks

    def neutral(self) -> None:
        self._set([NEUTRAL_PWM] * 6, self.override_t)


def norm(pwm: int) -> float:
    """A stick channel as -1..1."""
    return clamp((pwm - NEUTRAL_PWM) / 400.0, -1.0, 1.0)


def throttle_control_in(pwm: int) -> float:
    """The throttle channel as ArduPilot's control_in, 0..1000."""
    return clamp((pwm - 1100) / 800.0 * 1000.0, 0.0, 1000.0)


def pilot_climb_rate_cm_s(
    control_in: float, gain: float, deadzone_pwm: float, speed_up: float, speed_down: float
) -> float:
    """ArduSub's get_pilot_desired_climb_rate: a deadband around mid stick, linear outside."""
    mid = 500.0
    dz = clamp(deadzone_pwm, 0.0, 400.0) * gain
    top, bottom = mid + dz, mid - dz
    if control_in < bottom:
        return speed_down * (control_in - bottom) / bottom
    if control_in > top:
        return speed_up * (control_in - top) / (1000.0 - top)
    return 0.0


def sticks_of(pwm: list[int]) -> Sticks:
    return (
        norm(pwm[FORWARD]),
        norm(pwm[LATERAL]),
        norm(pwm[YAW]),
        norm(pwm[THROTTLE]),
        throttle_control_in(pwm[THROTTLE]),
    )


NEUTRAL_STICKS: Sticks = (0.0, 0.0, 0.0, 0.0, 500.0)


def mix(forward: float, lateral: float, yaw: float, throttle: float) -> list[float]:
    """Six motor outputs (-1..1) for the demands (each -1..1; throttle + is up).

    Horizontal motors 1-4 take forward + lateral x (-1, 1, 1, -1) + yaw x (-1, 1, -1, 1);
    translation is scaled down when it would leave no room for the yaw demand.
    """
    yaw = clamp(yaw, -1.0, 1.0)
    a, b = forward - lateral, forward + lateral  # motors 1 and 4, motors 2 and 3
    room = 1.0 - abs(yaw)
    peak = max(abs(a), abs(b))
    if peak > room:
        a, b = a * room / peak, b * room / peak
    thr = clamp(throttle, -1.0, 1.0)
    return [a - yaw, b + yaw, b - yaw, a + yaw, thr, thr]
