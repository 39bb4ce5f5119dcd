"""MAVLink <-> seapick, as a table of pure functions (after keelson's MAVLink connector).

Inbound: ``DECODERS[msg type](state, msg, now)`` updates the VehicleState and may return an event
(``Ack``, ``ParamValue``, ``Origin``, ``Text``, ``Heartbeat``, ``Rebooted``) for the service to act on. Outbound: functions
that build the pymavlink messages the service sends. No I/O here; units are converted once, here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub
from services.vehicle.state import VehicleState, finite

UINT16_UNKNOWN = 65535
STATUSTEXT_CHUNK = 50  # chars per STATUSTEXT; a shorter chunk ends a multi-part text


@dataclass(frozen=True)
class Ack:
    command: int
    result: int
    progress: int = 0


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float
    index: int = 65535  # 65535: the answer to a read by name or a set
    count: int = 0


@dataclass(frozen=True)
class Origin:
    """GPS_GLOBAL_ORIGIN: the autopilot has an EKF origin."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class Text:
    severity: int
    text: str


@dataclass(frozen=True)
class Heartbeat:
    """The autopilot's HEARTBEAT arrived: armed/mode may have changed."""


@dataclass(frozen=True)
class Rebooted:
    """The autopilot's uptime went back: it restarted with fresh state."""


Event = Ack | ParamValue | Origin | Text | Heartbeat | Rebooted | None
Decoder = Callable[[VehicleState, Any, float], Event]


# -- inbound -------------------------------------------------------------------------------
def _boot_time(state: VehicleState, msg: Any) -> bool:
    return state.link.on_boot_time(int(msg.time_boot_ms))


def on_heartbeat(state: VehicleState, msg: Any, now: float) -> Event:
    state.link.on_heartbeat(now)
    state.armed = bool(msg.base_mode & ardusub.ARMED_FLAG)
    state.custom_mode = int(msg.custom_mode)
    state.system_status = int(msg.system_status)
    state.failsafes.on_status(state.system_status, now)
    return Heartbeat()


def on_sys_status(state: VehicleState, msg: Any, now: float) -> Event:
    volts = None if msg.voltage_battery in (UINT16_UNKNOWN, 0) else msg.voltage_battery / 1000.0
    amps = None if msg.current_battery < 0 else msg.current_battery / 100.0
    pct = None if msg.battery_remaining < 0 else int(msg.battery_remaining)
    state.battery, state.battery_t = (volts, amps, pct), now
    leak_bit = mavlink.MAV_SYS_STATUS_SENSOR_LEAK
    present = getattr(msg, "onboard_control_sensors_present_extended", 0)
    if (
        msg.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_EXTENSION_USED
        and present & leak_bit
    ):
        state.failsafes.leak_sensor = not (msg.onboard_control_sensors_health_extended & leak_bit)
    return None


def on_global_position_int(state: VehicleState, msg: Any, now: float) -> Event:
    rebooted = _boot_time(state, msg)
    if rebooted:  # a restarted autopilot has no EKF origin until it is set again
        state.origin_alt_m = None
    # mm, up positive. Depth is measured from the EKF origin, the frame ArduSub's depth targets
    # are held in: relative_alt is from home, which ArduSub moves to where the vehicle is when
    # it arms once it has a position (a DVL), so it can be off by the depth it armed at. alt is
    # valid once the EKF has an origin; before that relative_alt is all there is.
    if state.origin_alt_m is not None:
        state.depth_ekf_m = state.origin_alt_m - msg.alt / 1000.0
    else:
        state.depth_ekf_m = -msg.relative_alt / 1000.0
    state.depth_rate_m_s = msg.vz / 100.0  # cm/s, down positive
    state.depth_ekf_t = now
    return Rebooted() if rebooted else None


def on_scaled_pressure2(state: VehicleState, msg: Any, now: float) -> Event:
    # the Bar30 on ArduSub: hPa, cdegC
    state.pressure_pa = finite(msg.press_abs * 100.0)
    state.water_temperature_c = msg.temperature / 100.0
    state.pressure_t = now
    return None


def on_attitude(state: VehicleState, msg: Any, now: float) -> Event:
    values = (finite(msg.roll), finite(msg.pitch), finite(msg.yaw), finite(msg.yawspeed))
    if None in values:
        return None
    state.attitude, state.attitude_t = values, now  # type: ignore[assignment]
    return Rebooted() if _boot_time(state, msg) else None


def on_system_time(state: VehicleState, msg: Any, now: float) -> Event:
    return Rebooted() if _boot_time(state, msg) else None


def on_local_position_ned(state: VehicleState, msg: Any, now: float) -> Event:
    pos = (finite(msg.x), finite(msg.y), finite(msg.z))
    vel = (finite(msg.vx), finite(msg.vy), finite(msg.vz))
    if None in pos or None in vel:
        return None
    state.position_ned_m, state.velocity_ned_m_s = pos, vel  # type: ignore[assignment]
    state.local_position_t = now
    return None


def on_distance_sensor(state: VehicleState, msg: Any, now: float) -> Event:
    if msg.orientation != mavlink.MAV_SENSOR_ROTATION_PITCH_270:  # only the downward one
        return None
    state.distance_sensor_seen = True
    in_range = (
        msg.min_distance <= msg.current_distance <= msg.max_distance and msg.current_distance > 0
    )
    quality_ok = getattr(msg, "signal_quality", 0) != 1  # 1: invalid signal
    state.range_m = msg.current_distance / 100.0
    state.range_valid = in_range and quality_ok
    state.range_low = msg.current_distance < msg.min_distance  # closer than it can measure
    state.range_t = now
    if state.range_valid:
        state.note_seabed(now)
    return None


def on_rangefinder(state: VehicleState, msg: Any, now: float) -> Event:
    # ArduPilot's RANGEFINDER (downward primary): used only if DISTANCE_SENSOR never came
    if state.distance_sensor_seen:
        return None
    dist = finite(msg.distance)
    state.range_m, state.range_valid, state.range_t = dist, dist is not None and dist > 0, now
    return None


def on_command_ack(state: VehicleState, msg: Any, now: float) -> Event:
    return Ack(int(msg.command), int(msg.result), int(getattr(msg, "progress", 0) or 0))


def on_param_value(state: VehicleState, msg: Any, now: float) -> Event:
    value = finite(msg.param_value)
    name = _text(msg.param_id)
    if value is None:
        return None
    return ParamValue(name, value, int(msg.param_index), int(msg.param_count))


def on_gps_global_origin(state: VehicleState, msg: Any, now: float) -> Event:
    state.origin_alt_m = msg.altitude / 1000.0
    return Origin(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)


def on_statustext(state: VehicleState, msg: Any, now: float) -> Event:
    chunk = _text(msg.text)
    text_id = int(getattr(msg, "id", 0) or 0)
    if text_id:  # a multi-part text: collect until a short chunk
        parts = state.text_chunks.setdefault(text_id, [])
        parts.append(chunk)
        if len(chunk) >= STATUSTEXT_CHUNK and len(parts) < 8:
            return None
        chunk = "".join(state.text_chunks.pop(text_id))
    state.failsafes.on_text(chunk, now)
    return Text(int(msg.severity), chunk)


def _text(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8", "replace")
    return raw.split("\x00", 1)[0].strip()


DECODERS: dict[str, Decoder] = {
    "HEARTBEAT": on_heartbeat,
    "SYS_STATUS": on_sys_status,
    "GLOBAL_POSITION_INT": on_global_position_int,
    "SCALED_PRESSURE2": on_scaled_pressure2,
    "ATTITUDE": on_attitude,
    "LOCAL_POSITION_NED": on_local_position_ned,
    "SYSTEM_TIME": on_system_time,
    "DISTANCE_SENSOR": on_distance_sensor,
    "RANGEFINDER": on_rangefinder,
    "COMMAND_ACK": on_command_ack,
    "PARAM_VALUE": on_param_value,
    "STATUSTEXT": on_statustext,
    "GPS_GLOBAL_ORIGIN": on_gps_global_origin,
}


def is_autopilot_heartbeat(msg: Any, target_component: int) -> bool:
    """A HEARTBEAT from the autopilot itself (not a GCS, camera or companion of the system)."""
    if msg.get_srcComponent() == target_component:
        return msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
    return False


def decode(
    state: VehicleState, msg: Any, now: float, target_system: int, target_component: int
) -> Event:
    """Route one received message: only the target system's; HEARTBEAT only its autopilot's."""
    if msg.get_srcSystem() != target_system:
        return None
    name = msg.get_type()
    if name == "HEARTBEAT" and not is_autopilot_heartbeat(msg, target_component):
        return None
    if name == "COMMAND_ACK" and getattr(msg, "target_system", 0) not in (0, state.gcs_sysid):
        return None  # an answer to another GCS
    decoder = DECODERS.get(name)
    return decoder(state, msg, now) if decoder is not None else None


# -- outbound ------------------------------------------------------------------------------
# SET_POSITION_TARGET_GLOBAL_INT with only z used: everything else ignored
DEPTH_ONLY_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
# SET_ATTITUDE_TARGET: attitude only (ArduSub keeps it as the no-GPS target for 5 s)
ATTITUDE_ONLY_MASK = (
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
)


def gcs_heartbeat() -> Any:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


def manual_control(target_system: int, x: int, y: int, z: int, r: int) -> Any:
    """MANUAL_CONTROL with no buttons (a button press would trigger its ArduSub function)."""
    return mavlink.MAVLink_manual_control_message(target_system, x, y, z, r, 0)


def depth_target(target_system: int, target_component: int, depth_m: float) -> Any:
    """ALT_HOLD depth target: alt in metres, negative below the surface."""
    return mavlink.MAVLink_set_position_target_global_int_message(
        0,
        target_system,
        target_component,
        mavlink.MAV_FRAME_GLOBAL_INT,
        DEPTH_ONLY_MASK,
        0,
        0,
        -float(depth_m),
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


def heading_quaternion(heading_rad: float) -> list[float]:
    """(w, x, y, z) of a level attitude with this yaw (MAVLink's order)."""
    return [math.cos(heading_rad / 2), 0.0, 0.0, math.sin(heading_rad / 2)]


def attitude_target(target_system: int, target_component: int, heading_rad: float) -> Any:
    return mavlink.MAVLink_set_attitude_target_message(
        0,
        target_system,
        target_component,
        ATTITUDE_ONLY_MASK,
        heading_quaternion(heading_rad),
        0.0,
        0.0,
        0.0,
        0.5,
    )


def command_long(
    target_system: int,
    target_component: int,
    command: int,
    params: tuple[float, ...],
    confirmation: int = 0,
) -> Any:
    p = (*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
    return mavlink.MAVLink_command_long_message(
        target_system, target_component, command, confirmation % 256, *p
    )


def message_interval(target_system: int, target_component: int, msgid: int, rate_hz: float) -> Any:
    interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0  # -1: stop the stream
    return command_long(
        target_system,
        target_component,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        (float(msgid), interval_us),
    )


def param_set(target_system: int, target_component: int, name: str, value: float) -> Any:
    return mavlink.MAVLink_param_set_message(
        target_system, target_component, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32
    )


def param_request_read(target_system: int, target_component: int, name: str) -> Any:
    return mavlink.MAVLink_param_request_read_message(
        target_system, target_component, name.encode(), -1
    )


def param_request_index(target_system: int, target_component: int, index: int) -> Any:
    return mavlink.MAVLink_param_request_read_message(target_system, target_component, b"", index)


def param_request_list(target_system: int, target_component: int) -> Any:
    return mavlink.MAVLink_param_request_list_message(target_system, target_component)


def request_message(target_system: int, target_component: int, msgid: int) -> Any:
    """MAV_CMD_REQUEST_MESSAGE: send ``msgid`` once (GPS_GLOBAL_ORIGIN when there is one)."""
    return command_long(
        target_system, target_component, mavlink.MAV_CMD_REQUEST_MESSAGE, (float(msgid),)
    )


def set_gps_global_origin(target_system: int, lat_deg: float, lon_deg: float, alt_m: float) -> Any:
    return mavlink.MAVLink_set_gps_global_origin_message(
        target_system, round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000), 0
    )
