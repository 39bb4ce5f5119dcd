"""Topics of the arm domain: the manipulator service (docs/manipulator.md)."""

from shared.messages import FrameTransforms, SceneUpdate
from shared.messages.arm import (
    ArmCommandReply,
    ArmGoto,
    ArmGripper,
    ArmState,
    ArmStop,
    ArmTrajectory,
    ArmVent,
)
from shared.topics.table import Topic

_USERS = ("sequencer", "teleop")


def _command(name: str, request: type, description: str) -> Topic:
    return Topic(f"manipulator/cmd/{name}", request, kind="command", qos="command",
                 reply=ArmCommandReply, access="control", publisher="manipulator", subscribers=_USERS,
                 description=description)  # fmt: skip


TOPICS: list[Topic] = [
    Topic(
        "manipulator/state",
        ArmState,
        rate_hz=25.0,
        publisher="manipulator",
        subscribers=(*_USERS, "logger"),
        description="motion state, target, model tip and backbone, setpoints and measured "
        "pressures, gripper, faults, driver link, the depth used for compensation and its age",
    ),
    Topic(
        "manipulator/scene",
        SceneUpdate,
        qos="log",
        rate_hz=5.0,
        publisher="manipulator",
        subscribers=("logger", "foxglove"),
        description="Foxglove 3-D scene in arm_mount: model backbone, tip estimate, target",
    ),
    Topic(
        "manipulator/tf",
        FrameTransforms,
        qos="log",
        rate_hz=5.0,
        publisher="manipulator",
        subscribers=("logger", "foxglove"),
        description="base_link -> arm_mount (the mount) and arm_mount -> gripper (tip estimate)",
    ),
    _command("goto", ArmGoto, "move the tip to a point (arm_mount, m); wait=true: reply on arrival"),
    _command("trajectory", ArmTrajectory,
             "follow a line, arc or polyline at a speed, 0.5 mm spacing; wait=true: reply at the end"),
    _command("gripper", ArmGripper, "open or close the soft gripper"),
    _command("stop", ArmStop, "abort the motion and hold the current setpoints"),
    _command("vent", ArmVent, "every driver channel to 0 kPa (safe); always accepted"),
]  # fmt: skip
