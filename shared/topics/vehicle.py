"""Topics of the vehicle domain: rows of the topic table (see shared/topics/table.py)."""

from shared.messages import Accepted, FrameTransforms
from shared.messages.vehicle import (
    ArmRequest,
    GotoRequest,
    HoldAltitudeRequest,
    HoldDepthRequest,
    HoldHeadingRequest,
    ManualInput,
    MavlinkPacket,
    MoveRequest,
    ParamReply,
    ParamRequest,
    ReleaseRequest,
    SetModeRequest,
    StatusText,
    VehicleLand,
    VehicleParams,
    VehicleTelemetry,
)
from shared.topics.table import Topic

_USERS = ("sequencer", "teleop", "logger")


def _command(name: str, request: type, description: str, reply: type = Accepted) -> Topic:
    return Topic(
        f"vehicle/cmd/{name}",
        request,
        kind="command",
        qos="command",
        reply=reply,
        access="control",
        publisher="vehicle",
        subscribers=("sequencer", "teleop"),
        description=description,
    )


TOPICS: list[Topic] = [
    Topic(
        "vehicle/telemetry",
        VehicleTelemetry,
        rate_hz=20.0,
        publisher="vehicle",
        subscribers=(*_USERS, "manipulator", "camera"),
        description="armed, mode, depth, altitude, attitude, local position, battery, leak, "
        "failsafes, autopilot link state and the service's holds",
    ),
    Topic(
        "vehicle/tf",
        FrameTransforms,
        rate_hz=20.0,
        publisher="vehicle",
        subscribers=("logger", "foxglove"),
        description="the vehicle pose: ned -> base_link",
    ),
    Topic(
        "vehicle/statustext",
        StatusText,
        qos="log",
        publisher="vehicle",
        subscribers=_USERS,
        description="the autopilot's STATUSTEXT messages (also on vehicle/log as foxglove.Log)",
    ),
    Topic(
        "vehicle/params",
        VehicleParams,
        qos="log",
        latched=True,
        publisher="vehicle",
        subscribers=("logger",),
        description="all the autopilot's parameters, read at connect (PARAM_REQUEST_LIST); once "
        "per connection and boot, so the dive log keeps the firmware's settings",
    ),
    Topic(
        "vehicle/mavlink",
        MavlinkPacket,
        qos="log",
        publisher="vehicle",
        subscribers=("logger",),
        description="every raw MAVLink frame on the autopilot link, both directions (.tlog export)",
    ),
    Topic(
        "vehicle/manual",
        ManualInput,
        rate_hz=25.0,
        publisher="teleop",
        subscribers=("vehicle",),
        description="pilot input; forwarded as MANUAL_CONTROL at 25 Hz, neutral when older than 0.5 s",
        access="pilot",
    ),
    _command(
        "arm", ArmRequest, "arm; answered when the autopilot confirms (COMMAND_ACK / HEARTBEAT)"
    ),
    _command("disarm", ArmRequest, "disarm; answered when the autopilot confirms"),
    _command(
        "set_mode",
        SetModeRequest,
        "switch the ArduSub mode by name (MANUAL, ALT_HOLD, SURFACE, ...)",
    ),
    _command("hold_depth", HoldDepthRequest, "hold a depth in ALT_HOLD (target streamed at 4 Hz)"),
    _command("hold_altitude", HoldAltitudeRequest, "hold a height above the seabed in ALT_HOLD"),
    _command(
        "hold_heading",
        HoldHeadingRequest,
        "hold a heading in ALT_HOLD (SET_ATTITUDE_TARGET at 2 Hz)",
    ),
    _command("release", ReleaseRequest, "stop streaming depth/heading targets and motion"),
    _command("move", MoveRequest, "MANUAL_CONTROL axes for a duration; answered when done"),
    _command("goto", GotoRequest, "go to a local north/east position (DVL) while holding depth"),
    _command(
        "land",
        VehicleLand,
        "land on the seabed (descend until contact, then hold down with thrust) or lift back "
        "to the hover altitude; answered once started, telemetry landing/bottom_contact follow",
    ),
    _command("param", ParamRequest, "read or set an autopilot parameter", reply=ParamReply),
]
