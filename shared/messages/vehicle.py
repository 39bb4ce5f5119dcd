"""Messages of the vehicle domain: ArduSub telemetry, the vehicle's commands, raw MAVLink.

Frames: ``ned`` (x north, y east, z down) and ``base_link`` (FRD), see shared/frames.py. Depth is
positive down from the surface; altitude is the downward rangefinder's range to the seabed.
Values the autopilot has not (or no longer) reported are ``None``, never NaN.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__ = [
    "ArmRequest",
    "GotoRequest",
    "HoldAltitudeRequest",
    "HoldDepthRequest",
    "HoldHeadingRequest",
    "ManualInput",
    "MavlinkPacket",
    "MoveRequest",
    "ParamReply",
    "ParamRequest",
    "ReleaseRequest",
    "VehicleParams",
    "SetModeRequest",
    "StatusText",
    "VehicleLand",
    "VehicleTelemetry",
]

LinkState = Literal["waiting", "connected", "lost"]
MotionSource = Literal["idle", "manual", "move", "goto"]
LandingPhase = Literal["hover", "descending", "landed", "lifting"]
AltitudeSource = Literal["none", "rangefinder", "seabed_memory"]
Vec3 = tuple[float, float, float]

# MANUAL_CONTROL's ranges (MAVLink): x forward, y right, r yaw right in -1000..1000; z 0..1000
# with 500 neutral, above 500 up.
Axis = Annotated[int, msgspec.Meta(ge=-1000, le=1000)]
Throttle = Annotated[int, msgspec.Meta(ge=0, le=1000)]
Timeout = Annotated[float, msgspec.Meta(gt=0.0, le=3600.0)]


class VehicleTelemetry(Message):
    """The vehicle's state as the autopilot reports it, plus what the service is doing."""

    # autopilot link: "waiting" (never heard), "connected", "lost" (no HEARTBEAT for 3 s)
    link: LinkState = "waiting"
    heartbeat_age_s: float | None = None
    autopilot_reboots: int = 0
    # the autopilot's uptime (time_boot_ms of its latest timed message): vehicle time, which
    # SITL in lockstep and the twin on the sim clock advance at their own pace
    boot_time_s: float | None = None
    armed: bool = False
    mode: str = ""  # ArduSub mode name (mode.h), "MODE_<n>" for a number it does not know
    custom_mode: int = -1
    system_status: str = ""  # MAV_STATE without the prefix: STANDBY, ACTIVE, CRITICAL, ...
    failsafe: list[str] = []  # active failsafes: leak, gcs, pilot_input, battery, ekf, ...
    leak: bool = False
    # depth: the EKF's (GLOBAL_POSITION_INT.relative_alt), else the Bar30 (SCALED_PRESSURE2)
    depth_m: float | None = None
    depth_rate_m_s: float | None = None  # positive descending
    pressure_pa: float | None = None  # Bar30 absolute pressure
    pressure_depth_m: float | None = None  # depth from the Bar30 alone
    water_temperature_c: float | None = None
    # downward rangefinder (DISTANCE_SENSOR): range to the seabed from the sensor
    # below the sounder's minimum range (0.3 m for a Ping: settling, landed) altitude is the
    # seabed depth last measured (recent, near) less the depth now: altitude_source says which
    altitude_m: float | None = None
    altitude_valid: bool = False
    altitude_source: AltitudeSource = "none"
    # depth_m + altitude_m while both are valid: base_link's depth were it resting on the
    # seabed (the sounder sits at the frame's bottom, shared.frames.Mounts.rangefinder_m)
    seabed_depth_m: float | None = None
    attitude_valid: bool = False
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0  # -pi..pi as ATTITUDE gives it
    heading_rad: float | None = None  # 0..2pi, clockwise from north
    yaw_rate_rad_s: float = 0.0
    # LOCAL_POSITION_NED (a DVL's dead reckoning on ArduSub)
    local_position_valid: bool = False
    local_position_age_s: float | None = None
    position_ned_m: Vec3 | None = None
    velocity_ned_m_s: Vec3 | None = None
    battery_voltage_v: float | None = None
    battery_current_a: float | None = None
    battery_remaining_pct: int | None = None
    # what the service is doing
    depth_target_m: float | None = None
    altitude_target_m: float | None = None
    heading_target_rad: float | None = None
    motion: MotionSource = "idle"
    goto_target_ned_m: tuple[float, float] | None = None
    manual_sent: tuple[int, int, int, int] = (0, 0, 500, 0)  # last MANUAL_CONTROL x, y, z, r
    # vehicle/cmd/land: hover, descending (to the seabed), landed (held down), lifting (back to
    # the hover altitude); bottom_contact: the seabed contact the service sees (altitude, still,
    # thrusting down), the one estimate of it on the bus
    landing: LandingPhase = "hover"
    bottom_contact: bool = False


class StatusText(Message):
    """One MAVLink STATUSTEXT from the autopilot (also published as a foxglove.Log)."""

    severity: Annotated[int, msgspec.Meta(ge=0, le=7)]  # MAV_SEVERITY: 0 EMERGENCY .. 7 DEBUG
    severity_name: str
    text: str


class VehicleParams(Message):
    """All the autopilot's parameters, read at connect (PARAM_REQUEST_LIST): published once per
    connection (and boot) when the list is complete, or after a stall with what came."""

    params: dict[str, float]
    expected: int  # PARAM_VALUE.param_count: how many the autopilot says it has
    complete: bool  # every index arrived


class MavlinkPacket(Message):
    """One raw MAVLink frame on the autopilot link, for the dive log (.tlog export)."""

    direction: Literal["rx", "tx"]
    data: bytes  # the whole frame; base64 in JSON
    msgid: int
    name: str
    sysid: int
    compid: int


class ManualInput(Message):
    """Pilot input streamed to ``vehicle/manual`` (teleop, 25-50 Hz), MANUAL_CONTROL's axes.

    The service forwards the newest at 25 Hz; input older than 0.5 s counts as neutral.
    """

    x: Axis = 0
    y: Axis = 0
    z: Throttle = 500
    r: Axis = 0
    source: str = ""


class ArmRequest(Message):
    """Arm or disarm (by the topic). ``force`` skips the autopilot's checks (21196)."""

    force: bool = False


class SetModeRequest(Message):
    """Switch the ArduSub mode by name: MANUAL, STABILIZE, ALT_HOLD, POSHOLD, SURFACE, ..."""

    mode: str


class HoldDepthRequest(Message):
    """Hold a depth in ALT_HOLD: the target is streamed until released or replaced.

    ``wait``: answer once within ``tolerance_m`` (for the settle time), else reject at
    ``timeout_s`` (the hold stays). ``switch_mode``: switch to ALT_HOLD first if needed.
    """

    depth_m: Annotated[float, msgspec.Meta(ge=0.0)]
    wait: bool = False
    tolerance_m: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.1
    timeout_s: Timeout = 30.0
    switch_mode: bool = False


class HoldAltitudeRequest(Message):
    """Hold a height above the seabed (downward rangefinder) in ALT_HOLD.

    The depth target follows the seabed estimate (depth + range, low-passed).
    """

    altitude_m: Annotated[float, msgspec.Meta(gt=0.0)]
    wait: bool = False
    tolerance_m: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.1
    timeout_s: Timeout = 30.0
    switch_mode: bool = False


class HoldHeadingRequest(Message):
    """Hold a heading (rad, clockwise from north) in ALT_HOLD with SET_ATTITUDE_TARGET."""

    heading_rad: float
    wait: bool = False
    tolerance_rad: Annotated[float, msgspec.Meta(gt=0.0, le=3.2)] = 0.05
    timeout_s: Timeout = 30.0
    switch_mode: bool = False


class ReleaseRequest(Message):
    """Stop what the service streams: depth/altitude target, heading target, move/goto."""

    depth: bool = True
    heading: bool = True
    motion: bool = True


class MoveRequest(Message, kw_only=True):
    """Send MANUAL_CONTROL axes for ``duration_s``, then neutral; answered when done."""

    x: Axis = 0
    y: Axis = 0
    z: Throttle = 500
    r: Axis = 0
    duration_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)]


class GotoRequest(Message):
    """Go to a local NED position (m, from LOCAL_POSITION_NED) with manual surge/sway while
    ALT_HOLD holds depth; answered when within ``tolerance_m`` and slow.

    ``hold``: keep station there afterwards until released or replaced.
    """

    north_m: float
    east_m: float
    tolerance_m: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.25
    timeout_s: Timeout = 120.0
    hold: bool = False


class VehicleLand(Message):
    """Land on the seabed or lift off it (issue 17: "land, then pick").

    "land": descend in ALT_HOLD (the depth target running down at up to ``max_descent_m_s``)
    until seabed contact is seen, then hold the vehicle down in STABILIZE with ``down_thrust``
    of full vertical thrust (MANUAL_CONTROL z below neutral; x, y, r stay free). "lift": back to
    ALT_HOLD at the altitude held before landing (or the service's ``lift_altitude_m``).
    Answered once the descent or the climb has started; telemetry ``landing`` follows it.
    """

    action: Literal["land", "lift"]
    down_thrust: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.3
    max_descent_m_s: Annotated[float, msgspec.Meta(gt=0.0, le=2.0)] = 0.25


class ParamRequest(Message):
    """Read (``value`` None) or set an autopilot parameter, e.g. FS_GCS_ENABLE."""

    name: Annotated[str, msgspec.Meta(min_length=1, max_length=16)]
    value: float | None = None


class ParamReply(Message):
    """The parameter's value as the autopilot reported it (PARAM_VALUE)."""

    name: str
    value: float
