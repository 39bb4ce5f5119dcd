"""What the simulated ArduSub says on MAVLink: one builder per message, from the simulator's state.

Contents and units follow ArduSub (GCS_MAVLink_Sub.cpp, GCS_Sub.cpp and ArduPilot's
GCS_Common.cpp): HEARTBEAT with MAV_TYPE_SUBMARINE and the custom mode; SCALED_PRESSURE2 is the
Bar30 (hPa); GLOBAL_POSITION_INT.relative_alt (mm, negative underwater) is valid from boot, its
lat/lon/alt only once the EKF origin is set; LOCAL_POSITION_NED only while there is a position
estimate (DVL bottom lock); DISTANCE_SENSOR is the downward echosounder. Pure: builders return
pymavlink message objects, packing happens in the channel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.vehicle.autopilot import Autopilot
from sim.vehicle.simulator import VehicleSim

EARTH_RADIUS_M = 6378137.0
FIRMWARE_VERSION = (4 << 24) | (7 << 16) | (0 << 8) | 0  # 4.7.0, FIRMWARE_VERSION_TYPE_DEV
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION
)
_DEPTH_CONTROL = (
    mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
INTERNAL_BARO_HPA = 1013.25
ENCLOSURE_TEMPERATURE_CDEG = 3500


@dataclass
class Origin:
    """The EKF origin (None until set: GLOBAL_POSITION_INT then has no lat/lon/alt)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


class Telemetry:
    """Builds messages from ``sim`` (its autopilot must be up: the caller checks)."""

    def __init__(self, sim: VehicleSim) -> None:
        self.sim = sim
        self.origin: Origin | None = None
        self.builders: dict[int, Callable[[Autopilot], mavlink.MAVLink_message | None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: self.scaled_pressure,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: self.scaled_pressure2,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: self.distance_sensor,
            mavlink.MAVLINK_MSG_ID_RANGEFINDER: self.rangefinder,
            mavlink.MAVLINK_MSG_ID_RC_CHANNELS: self.rc_channels,
            mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self.servo_output_raw,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self.gps_global_origin,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
        }

    def build(self, msgid: int, ap: Autopilot) -> mavlink.MAVLink_message | None:
        return self.builders[msgid](ap)

    def boot_ms(self, ap: Autopilot) -> int:
        return int((self.sim.t - ap.boot_t) * 1000.0) & 0xFFFFFFFF

    # -- identity and state ------------------------------------------------------------------
    def heartbeat(self, ap: Autopilot) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_SUBMARINE,
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            ap.base_mode(),
            ap.mode,
            ap.system_status(),
            3,
        )

    def sys_status(self, ap: Autopilot) -> mavlink.MAVLink_message:
        r = ap.readings
        enabled = _SENSORS & ~_DEPTH_CONTROL
        if ap.mode_name in (
            "ALT_HOLD",
            "AUTO",
            "GUIDED",
            "CIRCLE",
            "SURFACE",
            "POSHOLD",
            "SURFTRAK",
        ):
            enabled |= _DEPTH_CONTROL
        health = _SENSORS
        if not r.depth_sensor_ok:
            health &= ~mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        if not r.range_valid:
            health &= ~mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        if not ap.ahrs_healthy():
            health &= ~mavlink.MAV_SYS_STATUS_AHRS
        return mavlink.MAVLink_sys_status_message(
            _SENSORS,
            enabled,
            health,
            200,
            int(r.battery_v * 1000),
            int(r.battery_a * 100),
            r.battery_remaining_pct,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def system_time(self, ap: Autopilot) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_system_time_message(int(self.sim.t * 1e6), self.boot_ms(ap))

    def autopilot_version(self, ap: Autopilot) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES, FIRMWARE_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
        )

    # -- attitude and position ---------------------------------------------------------------
    def attitude(self, ap: Autopilot) -> mavlink.MAVLink_message:
        r = ap.readings
        return mavlink.MAVLink_attitude_message(
            self.boot_ms(ap), r.roll_rad, r.pitch_rad, r.yaw_rad, 0.0, 0.0, r.yaw_rate_rad_s
        )

    @staticmethod
    def _velocity_cm_s(ap: Autopilot) -> tuple[int, int, int]:
        vn, ve, vd = ap.est.velocity_ned
        return _cm_s(vn), _cm_s(ve), _cm_s(vd)

    def global_position_int(self, ap: Autopilot) -> mavlink.MAVLink_message:
        e = ap.est
        rel_mm = int(round(-e.depth_m * 1000.0))
        lat = lon = alt = 0
        if self.origin is not None:
            o = self.origin
            lat = int(round((o.lat_deg + math.degrees(e.north_m / EARTH_RADIUS_M)) * 1e7))
            lon = int(
                round(
                    (
                        o.lon_deg
                        + math.degrees(
                            e.east_m / (EARTH_RADIUS_M * math.cos(math.radians(o.lat_deg)))
                        )
                    )
                    * 1e7
                )
            )
            alt = int(round(o.alt_m * 1000.0)) + rel_mm
        vx, vy, vz = self._velocity_cm_s(ap)
        hdg = int(round(math.degrees(ap.readings.yaw_rad) * 100.0)) % 36000
        return mavlink.MAVLink_global_position_int_message(
            self.boot_ms(ap), lat, lon, alt, rel_mm, vx, vy, vz, hdg
        )

    def local_position_ned(self, ap: Autopilot) -> mavlink.MAVLink_message | None:
        e = ap.est
        if not e.position_ok:
            return None
        vn, ve, vd = e.velocity_ned
        return mavlink.MAVLink_local_position_ned_message(
            self.boot_ms(ap), e.north_m, e.east_m, e.depth_m, vn, ve, vd
        )

    def vfr_hud(self, ap: Autopilot) -> mavlink.MAVLink_message:
        e = ap.est
        speed = math.hypot(e.velocity_ned[0], e.velocity_ned[1])
        heading = int(round(math.degrees(ap.readings.yaw_rad))) % 360
        throttle = int(round(50.0 + 50.0 * ap.throttle_out))  # 50: no vertical thrust
        alt = self.origin.alt_m - e.depth_m if self.origin is not None else 0.0
        return mavlink.MAVLink_vfr_hud_message(speed, speed, heading, throttle, alt, e.climb_m_s)

    def gps_global_origin(self, ap: Autopilot) -> mavlink.MAVLink_message | None:
        o = self.origin
        if o is None:
            return None
        return mavlink.MAVLink_gps_global_origin_message(
            int(round(o.lat_deg * 1e7)),
            int(round(o.lon_deg * 1e7)),
            int(round(o.alt_m * 1000)),
            int(self.sim.t * 1e6),
        )

    def home_position(self, ap: Autopilot) -> mavlink.MAVLink_message | None:
        o = self.origin
        if o is None:
            return None
        return mavlink.MAVLink_home_position_message(
            int(round(o.lat_deg * 1e7)),
            int(round(o.lon_deg * 1e7)),
            int(round(o.alt_m * 1000)),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(self.sim.t * 1e6),
        )

    # -- sensors -----------------------------------------------------------------------------
    def scaled_pressure(self, ap: Autopilot) -> mavlink.MAVLink_message:
        """The flight controller's own barometer, inside the dry enclosure."""
        return mavlink.MAVLink_scaled_pressure_message(
            self.boot_ms(ap), INTERNAL_BARO_HPA, 0.0, ENCLOSURE_TEMPERATURE_CDEG, 0
        )

    def scaled_pressure2(self, ap: Autopilot) -> mavlink.MAVLink_message | None:
        """The external Bar30: absolute water pressure (hPa) and water temperature (cdegC)."""
        r = ap.readings
        if not r.depth_sensor_ok:
            return None
        return mavlink.MAVLink_scaled_pressure2_message(
            self.boot_ms(ap), r.pressure_pa / 100.0, 0.0, int(round(r.water_temperature_c * 100)), 0
        )

    def battery_status(self, ap: Autopilot) -> mavlink.MAVLink_message:
        r = ap.readings
        volts = [min(int(r.battery_v * 1000), 65534)] + [65535] * 9
        return mavlink.MAVLink_battery_status_message(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            volts,
            int(r.battery_a * 100),
            int(r.battery_consumed_mah),
            -1,
            r.battery_remaining_pct,
            0,
            mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
        )

    def distance_sensor(self, ap: Autopilot) -> mavlink.MAVLink_message:
        r, spec = ap.readings, self.sim.sensors.spec
        # ArduPilot: 0 unknown, 1 invalid (out of range), 100 perfect
        return mavlink.MAVLink_distance_sensor_message(
            self.boot_ms(ap),
            int(spec.range_min_m * 100),
            int(spec.range_max_m * 100),
            int(round(r.range_m * 100)),
            mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND,
            0,
            mavlink.MAV_SENSOR_ROTATION_PITCH_270,
            0,
            0.0,
            0.0,
            [0.0, 0.0, 0.0, 0.0],
            100 if r.range_valid else 1,
        )

    def rangefinder(self, ap: Autopilot) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_rangefinder_message(ap.readings.range_m, 0.0)

    # -- pilot input and motors --------------------------------------------------------------
    def rc_channels(self, ap: Autopilot) -> mavlink.MAVLink_message:
        ch = list(ap.rc.pwm) + [0] * 12
        return mavlink.MAVLink_rc_channels_message(self.boot_ms(ap), 6, *ch[:18], 255)

    def servo_output_raw(self, ap: Autopilot) -> mavlink.MAVLink_message:
        pwm = [int(1500 + 400 * u) if ap.armed else 1500 for u in ap.outputs] + [0, 0]
        return mavlink.MAVLink_servo_output_raw_message(
            int((self.sim.t - ap.boot_t) * 1e6) & 0xFFFFFFFF, 0, *pwm
        )

    # -- replies -----------------------------------------------------------------------------
    @staticmethod
    def statustext(severity: int, text: str) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])

    @staticmethod
    def command_ack(command: int, result: int, sysid: int, compid: int) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_command_ack_message(command, result, 0, 0, sysid, compid)

    def param_value(self, index: int, name: str | None = None) -> mavlink.MAVLink_message:
        store = self.sim.params
        p = store.table[index]
        return mavlink.MAVLink_param_value_message(
            (name or p.name).encode(), store[p.name], p.type, len(store), index
        )


def _cm_s(v_m_s: float) -> int:
    return int(max(-32768.0, min(32767.0, v_m_s * 100.0)))
