"""The simulated ArduSub: modes, arming, pilot input, failsafes and controllers (pure, no I/O).

Behaviour follows ArduSub's own code (ArduSub/mode.h, mode.cpp, mode_althold.cpp,
mode_surface.cpp, joystick.cpp, failsafe.cpp, GCS_MAVLink_Sub.cpp) and what ArduSub SITL
4.7.0-dev is seen to do (see /work/shared/notes/ardusub.md and docs/sim-vehicle.md). The MAVLink
layer (sim/vehicle/gcs.py) calls the methods here; ``update`` runs once per physics step and
returns the six motor outputs. Times are seconds of the simulation clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim.vehicle import pilot
from sim.vehicle.controllers import (
    DepthController,
    HeadingController,
    PositionController,
    YawGains,
    clamp,
)
from sim.vehicle.failsafe import Failsafes
from sim.vehicle.modes import (
    ACCEPTED,
    ACRO,
    ALT_HOLD,
    AUTO,
    CIRCLE,
    DISPLAY_NAMES,
    FAILED,
    FLAG_ARMED,
    FLAG_CUSTOM,
    FLAG_GUIDED,
    FLAG_MANUAL,
    FLAG_STABILIZE,
    GUIDED,
    GUIDED_BASE_MODE,
    MANUAL,
    MODE_NAMES,
    MOTOR_DETECT,
    NEEDS_DEPTH,
    NEEDS_POSITION,
    POSHOLD,
    SEV_CRITICAL,
    SEV_INFO,
    SEV_WARNING,
    STABILIZE,
    STATE_ACTIVE,
    STATE_CRITICAL,
    STATE_STANDBY,
    SURFACE,
    SURFTRAK,
)
from sim.vehicle.params import ParamStore
from sim.vehicle.physics import GRAVITY
from sim.vehicle.sensors import ATMOSPHERE_PA, Readings

ATTITUDE_TARGET_TIMEOUT_S = 5.0  # SET_ATTITUDE_TARGET replaces the pilot's attitude this long
YAW_SETTLE_S = 0.25  # after pilot yaw input, wait this long before holding the new heading
POSITION_LOST_S = 5.0  # no DVL lock this long: no position estimate
BOTTOM_DETECT_S = 1.0
MOTOR_DETECT_S = 2.0


@dataclass
class Estimate:
    """The autopilot's view of the vehicle (its 'EKF'), from the sensor readings."""

    depth_m: float = 0.0
    climb_m_s: float = 0.0
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    position_ok: bool = False
    range_m: float | None = None
    last_lock_t: float = -1e18


@dataclass
class Guided:
    target_ne: tuple[float, float] = (0.0, 0.0)
    target_up_m: float = 0.0
    yaw_rad: float | None = None


@dataclass
class Outbox:
    """What the autopilot wants said: STATUSTEXTs and 'send a HEARTBEAT now'."""

    texts: list[tuple[int, str]] = field(default_factory=list)
    heartbeat: bool = False


class Autopilot:
    """One boot of the simulated ArduSub. A reboot is a new instance (parameters persist)."""

    def __init__(
        self,
        params: ParamStore,
        boot_t: float,
        ahrs_init_s: float = 1.0,
        pilot_input_failsafe: bool = False,
    ) -> None:
        self.params = params
        self.p = params.values  # read by canonical name, every step
        self.boot_t = boot_t
        self.t = boot_t
        self.ahrs_init_s = ahrs_init_s
        self.armed = False
        self.mode = MANUAL
        self.mode_t = boot_t
        self.failsafe = Failsafes(pilot_input_failsafe)  # pilot input: hardware only
        self.out = Outbox()
        self.est = Estimate()
        self.readings = Readings()
        self.rc = pilot.RcInput()
        p = self.p
        self.gain = pilot.joystick_gain(
            p["JS_GAIN_DEFAULT"], p["JS_GAIN_MIN"], p["JS_GAIN_MAX"], p["JS_GAIN_STEPS"]
        )
        self.depth = DepthController()
        self.heading = HeadingController()
        self.position = PositionController()
        self.guided = Guided()
        self.gcs_last_seen: float | None = None  # never seen: no GCS failsafe (ArduPilot's rule)
        self.pilot_last_input = boot_t
        self.attitude_target: tuple[float, float] | None = None  # (yaw, time)
        self.last_pilot_heading = 0.0
        self.last_yaw_input_t = -1e18
        self.at_surface = False
        self.at_bottom = False
        self._bottom_since: float | None = None
        self.surftrak_range_m: float | None = None
        self.leak = False
        self.outputs = [0.0] * 6
        self.throttle_out = 0.0  # vertical demand, -1..1 (VFR_HUD throttle)
        self.text(SEV_INFO, "ArduSub V4.7.0-dev (seapick sim)")
        self.text(SEV_INFO, "Frame: VECTORED")

    # -- what the GCS sees -------------------------------------------------------------------
    def text(self, severity: int, message: str) -> None:
        self.out.texts.append((severity, message))

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))

    def base_mode(self) -> int:
        flags = FLAG_STABILIZE | FLAG_MANUAL | FLAG_CUSTOM
        if self.mode in GUIDED_BASE_MODE:
            flags |= FLAG_GUIDED
        return flags | (FLAG_ARMED if self.armed else 0)

    def system_status(self) -> int:
        if self.failsafe.triggered():
            return STATE_CRITICAL
        return STATE_ACTIVE if self.armed else STATE_STANDBY

    def ahrs_healthy(self) -> bool:
        return self.t - self.boot_t >= self.ahrs_init_s

    def depth_sensor_ok(self) -> bool:
        return self.readings.depth_sensor_ok

    # -- inputs from the GCS -------------------------------------------------------------------
    def gcs_sysid(self) -> int:
        return int(self.p["MAV_GCS_SYSID"])

    def heartbeat_from(self, sysid: int) -> None:
        if sysid == self.gcs_sysid():
            self.gcs_last_seen = self.t

    def manual_control(self, sysid: int, x: int, y: int, z: int, r: int) -> bool:
        """MANUAL_CONTROL: obeyed only from the GCS sysid, where it also counts as a heartbeat."""
        if sysid != self.gcs_sysid():
            return False
        p = self.p
        self.rc.manual_control(x, y, z, r, self.gain, p["JS_THR_GAIN"], self.t)
        self.pilot_last_input = self.gcs_last_seen = self.t
        return True

    def rc_override(self, sysid: int, channels: list[int]) -> bool:
        if sysid != self.gcs_sysid():
            return False
        self.rc.rc_override(channels, self.t)
        self.pilot_last_input = self.gcs_last_seen = self.t
        return True

    def set_depth_target(self, alt_m: float) -> bool:
        """SET_POSITION_TARGET_GLOBAL_INT with z only: ALT_HOLD's target (alt, up, metres)."""
        if self.mode != ALT_HOLD or not math.isfinite(alt_m):
            return False
        self.depth.set_target(alt_m)
        return True

    def set_attitude_target(self, q: tuple[float, float, float, float]) -> bool:
        """SET_ATTITUDE_TARGET with throttle ignored: its heading for the next 5 s (w, x, y, z)."""
        w, x, y, z = q
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not math.isfinite(n) or n < 1e-6:
            return False
        w, x, y, z = w / n, x / n, y / n, z / n
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        self.attitude_target = (yaw, self.t)
        return True

    def set_guided_position(self, north_m: float, east_m: float, up_m: float | None) -> bool:
        if self.mode != GUIDED or not all(map(math.isfinite, (north_m, east_m))):
            return False
        self.guided.target_ne = (north_m, east_m)
        if up_m is not None and math.isfinite(up_m):
            self.guided.target_up_m = up_m
        return True

    def set_guided_yaw(self, yaw_rad: float) -> None:
        self.guided.yaw_rad = yaw_rad

    def set_leak(self, leak: bool) -> None:
        self.leak = leak

    # -- arming and modes --------------------------------------------------------------------
    def prearm_failure(self) -> str:
        if not self.ahrs_healthy():
            return "AHRS not healthy"
        if not self.depth_sensor_ok():
            return "Baro not healthy"
        minimum = self.p["BATT_ARM_VOLT"]
        if minimum > 0 and self.readings.battery_v < minimum:
            return "Battery 1 below minimum arming voltage"
        return ""

    def arm(self, force: bool = False) -> int:
        if self.armed:
            return ACCEPTED
        if not force and self.p["ARMING_CHECK"] != 0:
            reason = self.prearm_failure()
            if reason:
                self.text(SEV_CRITICAL, f"PreArm: {reason}")
                return FAILED
        self.armed = True
        self.last_pilot_heading = self.est.yaw_rad
        self.heading.relax(self.est.yaw_rad)
        self.text(SEV_INFO, "Arming motors")
        self.out.heartbeat = True
        return ACCEPTED

    def disarm(self) -> int:
        if self.armed:
            self.armed = False
            self.text(SEV_INFO, "Disarming motors")
            self.out.heartbeat = True
        return ACCEPTED

    def set_mode(self, number: int) -> bool:
        """Sub::set_mode: False (with ArduSub's STATUSTEXT) when the mode cannot be entered."""
        if number == self.mode:
            return True
        name = DISPLAY_NAMES.get(number, MODE_NAMES.get(number))
        if name is None:
            self.text(SEV_WARNING, f"No such mode {number}")
            return False
        if number in NEEDS_POSITION and not self.est.position_ok:
            self.text(SEV_WARNING, f"Mode change failed: {name} requires position")
            return False
        if number in NEEDS_DEPTH and not self.depth_sensor_ok():
            self.text(SEV_WARNING, "Depth sensor is not connected.")
            self.text(SEV_WARNING, f"Flight mode change failed {name}")
            return False
        if number == AUTO:  # no mission is ever loaded in the simulator
            self.text(SEV_WARNING, f"Flight mode change failed {name}")
            return False
        up = -self.est.depth_m
        if number in NEEDS_DEPTH:
            self.depth.relax(up)
        self.position.relax(self.est.north_m, self.est.east_m)
        if number in (GUIDED, CIRCLE):
            self.guided = Guided((self.est.north_m, self.est.east_m), up, None)
        self.surftrak_range_m = None
        self.last_pilot_heading = self.est.yaw_rad
        self.mode, self.mode_t = number, self.t
        self.out.heartbeat = True
        return True

    # -- the main loop -------------------------------------------------------------------------
    def update(self, t: float, dt: float, readings: Readings) -> list[float]:
        self.t = t
        self.readings = readings
        self._estimate(readings)
        self._detect_surface_and_bottom()
        self.failsafe.check(self)
        if not self.armed:
            self._relax()
            self.outputs = [0.0] * 6
            self.throttle_out = 0.0
            return self.outputs
        forward, lateral, yaw, throttle = self._run_mode(dt)
        self.throttle_out = throttle
        self.outputs = pilot.mix(forward, lateral, yaw, throttle)
        return self.outputs

    def _estimate(self, r: Readings) -> None:
        e = self.est
        if r.depth_sensor_ok:
            density = self.p["BARO_SPECIFIC_GR"] * 1000.0
            e.depth_m = (r.pressure_pa - ATMOSPHERE_PA) / (density * GRAVITY)
        e.climb_m_s = r.climb_m_s
        e.yaw_rad, e.yaw_rate_rad_s = r.yaw_rad, r.yaw_rate_rad_s
        if r.dvl_lock:
            e.last_lock_t = self.t
            e.north_m, e.east_m = r.dvl_position_ne
            e.velocity_ned = (r.dvl_velocity_ned[0], r.dvl_velocity_ned[1], -r.climb_m_s)
        e.position_ok = self.ahrs_healthy() and self.t - e.last_lock_t < POSITION_LOST_S
        e.range_m = r.range_m if r.range_valid else None

    def _detect_surface_and_bottom(self) -> None:
        surface_m = self.p["SURFACE_DEPTH"] * 0.01
        up = -self.est.depth_m
        self.at_surface = up > (surface_m - 0.05 if self.at_surface else surface_m)
        pushing_down = self.armed and self.throttle_out <= -0.95 and abs(self.est.climb_m_s) < 0.05
        if not pushing_down:
            self._bottom_since = None
            self.at_bottom = False
        elif self._bottom_since is None:
            self._bottom_since = self.t
        elif self.t - self._bottom_since >= BOTTOM_DETECT_S:
            self.at_bottom = True

    def _relax(self) -> None:
        e = self.est
        self.depth.relax(-e.depth_m)
        self.heading.relax(e.yaw_rad)
        self.position.relax(e.north_m, e.east_m)
        self.last_pilot_heading = e.yaw_rad

    def _sticks(self) -> pilot.Sticks:
        if self.failsafe.pilot_input:
            return pilot.NEUTRAL_STICKS
        return self.rc.sticks(self.t, self.p["RC_OVERRIDE_TIME"])

    def _run_mode(self, dt: float) -> tuple[float, float, float, float]:
        forward, lateral, yaw_in, throttle_in, control_in = self._sticks()
        m = self.mode
        if m == MANUAL:
            return forward, lateral, yaw_in, throttle_in
        if m == MOTOR_DETECT:
            if self.t - self.mode_t >= MOTOR_DETECT_S:
                self.set_mode(MANUAL)
            return 0.0, 0.0, 0.0, 0.0
        if m == ACRO:
            return forward, lateral, self._yaw_rate(yaw_in, dt), throttle_in
        if m == STABILIZE:
            return forward, lateral, self._yaw(yaw_in, dt, use_target=False), throttle_in
        if m == SURFACE:
            if self.at_surface:
                self.set_mode(ALT_HOLD)
            p = self.p
            climb = clamp(abs(p["WPNAV_SPEED_UP"]), 1.0, p["PILOT_SPEED_UP"]) / 100.0
            self.depth.move_target(climb, dt)
            return forward, lateral, self._yaw(yaw_in, dt, use_target=False), self._depth(dt)
        yaw = self._yaw(yaw_in, dt, use_target=m in (ALT_HOLD, SURFTRAK, POSHOLD))
        if m in (GUIDED, CIRCLE):
            if self.guided.yaw_rad is not None:
                self.heading.target_rad = self.guided.yaw_rad
                yaw = self._hold_heading(dt)
            self.depth.set_target(self.guided.target_up_m)
            self.position.target_ne = self.guided.target_ne
            fwd, lat = self._hold_position(dt, self.p["WPNAV_SPEED"] / 100.0)
            return fwd, lat, yaw, self._depth(dt)
        climb_cm_s = self._pilot_climb(control_in)
        if m == SURFTRAK:
            self._surftrak(climb_cm_s)
        throttle = self._depth(dt, climb_cm_s, althold=True)
        if m == POSHOLD:
            if forward or lateral:  # the pilot moves it: hold the new place when released
                self.position.relax(self.est.north_m, self.est.east_m)
            else:
                forward, lateral = self._hold_position(dt, 0.5)
        return forward, lateral, yaw, throttle

    # -- the control laws ----------------------------------------------------------------------
    def _pilot_yaw_rate(self, yaw_in: float) -> float:
        return math.radians(yaw_in * 45.0 * self.p["ACRO_YAW_P"])

    def _yaw_gains(self) -> YawGains:
        p = self.p
        return YawGains(
            angle_p=p["ATC_ANG_YAW_P"],
            rate_p=p["ATC_RAT_YAW_P"],
            rate_i=p["ATC_RAT_YAW_I"],
            rate_imax=p["ATC_RAT_YAW_IMAX"],
            slew_rad_s=math.radians(p["ATC_SLEW_YAW"] / 100.0),
            accel_rad_s2=math.radians(p["ATC_ACCEL_Y_MAX"] / 100.0),
            input_tc_s=p["ATC_INPUT_TC"],
            target_filter_hz=p["ATC_RAT_YAW_FLTT"],
            rate_max_rad_s=math.radians(p["ATC_RATE_Y_MAX"] or 360.0),
        )

    def _yaw_rate(self, yaw_in: float, dt: float) -> float:
        e = self.est
        rate = self._pilot_yaw_rate(yaw_in)
        return self.heading.rate(rate, e.yaw_rad, e.yaw_rate_rad_s, dt, self._yaw_gains())

    def _hold_heading(self, dt: float) -> float:
        e = self.est
        return self.heading.hold(e.yaw_rad, e.yaw_rate_rad_s, dt, self._yaw_gains())

    def _yaw(self, yaw_in: float, dt: float, use_target: bool) -> float:
        """ModeAlthold::run_pre's yaw: an attitude target (5 s), else pilot rate, else hold."""
        t = self.t
        if (
            use_target
            and self.attitude_target
            and t - self.attitude_target[1] < ATTITUDE_TARGET_TIMEOUT_S
        ):
            self.heading.target_rad = self.attitude_target[0]
            return self._hold_heading(dt)
        if yaw_in:
            self.last_pilot_heading = self.est.yaw_rad
            self.last_yaw_input_t = t
            return self._yaw_rate(yaw_in, dt)
        if t < self.last_yaw_input_t + YAW_SETTLE_S:  # let the turn stop, then hold there
            self.last_pilot_heading = self.est.yaw_rad
            return self._yaw_rate(0.0, dt)
        self.heading.target_rad = self.last_pilot_heading
        return self._hold_heading(dt)

    def _pilot_climb(self, control_in: float) -> float:
        p = self.p
        up = p["PILOT_SPEED_UP"]
        down = p["PILOT_SPEED_DN"] or up
        rate = pilot.pilot_climb_rate_cm_s(control_in, self.gain, p["THR_DZ"], up, down)
        return clamp(rate, -down, up)

    def _depth(self, dt: float, climb_cm_s: float = 0.0, althold: bool = False) -> float:
        p, e = self.p, self.est
        up = -e.depth_m
        if althold:
            if abs(climb_cm_s) < 0.05:
                if self.at_surface:
                    self.depth.set_target(min(self.depth.target_up_m, p["SURFACE_DEPTH"] * 0.01))
                elif self.at_bottom:
                    self.depth.set_target(max(up + 0.10, self.depth.target_up_m))
            self.depth.move_target(climb_cm_s / 100.0, dt)
        speed_up = p["PILOT_SPEED_UP"] / 100.0
        speed_down = (p["PILOT_SPEED_DN"] or p["PILOT_SPEED_UP"]) / 100.0
        throttle = self.depth.update(
            up,
            e.climb_m_s,
            dt,
            p["PSC_POSZ_P"],
            p["PSC_VELZ_P"],
            p["PSC_VELZ_I"],
            speed_up,
            speed_down,
            p["PILOT_ACCEL_Z"] / 100.0,
        )
        if althold:  # less upward thrust near the surface, so it does not breach
            to_surface = clamp(p["SURFACE_DEPTH"] * 0.01 - up, 0.0, 1.0)
            smt = p["SURFACE_MAX_THR"]
            throttle = min(throttle, smt + (1.0 - smt) * to_surface)
        return throttle

    def _surftrak(self, climb_cm_s: float) -> None:
        """SURFTRAK: hold the rangefinder distance seen when it was entered (or last moved)."""
        rng = self.est.range_m
        below = -self.est.depth_m < self.p["SURFTRAK_DEPTH"] * 0.01
        if rng is None or not below or abs(climb_cm_s) >= 0.05:
            self.surftrak_range_m = None
            return
        if self.surftrak_range_m is None:
            self.surftrak_range_m = rng
        self.depth.set_target(-self.est.depth_m - (rng - self.surftrak_range_m))

    def _hold_position(self, dt: float, max_speed: float) -> tuple[float, float]:
        p, e = self.p, self.est
        return self.position.update(
            e.north_m,
            e.east_m,
            e.velocity_ned[:2],
            e.yaw_rad,
            dt,
            p["PSC_POSXY_P"],
            p["PSC_VELXY_P"],
            p["PSC_VELXY_I"],
            max_speed,
        )
