"""Topics of the mission domain: the sequencer and perception (see shared/topics/table.py)."""

from shared.messages import Accepted, Empty
from shared.messages.mission import (
    AbortRequest,
    GraspVerdict,
    JudgeGrasp,
    MissionEvent,
    MissionSummary,
    SequencerState,
    Targets,
)
from shared.messages.servo import ServoOffset, ServoTarget
from shared.topics.table import Topic

_SURFACE = ("teleop", "logger", "seapick dive", "seapick mission")

TOPICS: list[Topic] = [
    Topic(
        "sequencer/state",
        SequencerState,
        rate_hz=2.0,
        publisher="sequencer",
        subscribers=_SURFACE,
        description="mission state (search, descend, settle, pick, place, surface, ...), counts, "
        "step; at 2 Hz and on every change",
    ),
    Topic(
        "sequencer/event",
        MissionEvent,
        qos="log",
        publisher="sequencer",
        subscribers=_SURFACE,
        description="mission events: state changes, target seen/lost, pick attempt/result, "
        "place, pause, abort, failsafe",
    ),
    Topic(
        "sequencer/summary",
        MissionSummary,
        qos="log",
        rate_hz=1.0,
        publisher="sequencer",
        subscribers=_SURFACE,
        description="the mission's result (seen, picked, placed, success rate, dive time, max "
        "depth, distance); when it ends, then at 1 Hz",
    ),
    Topic(
        "sequencer/cmd/pause",
        Empty,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sequencer",
        subscribers=("teleop", "seapick mission"),
        description="pause the mission: the vehicle holds station, the arm holds",
    ),
    Topic(
        "sequencer/cmd/resume",
        Empty,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sequencer",
        subscribers=("teleop", "seapick mission"),
        description="resume a paused mission",
    ),
    Topic(
        "sequencer/cmd/abort",
        AbortRequest,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sequencer",
        subscribers=("teleop", "seapick mission"),
        description="abort: the arm stops and vents, the vehicle surfaces (or holds depth)",
    ),
    Topic(
        "perception/targets",
        Targets,
        rate_hz=5.0,
        publisher="perception",
        subscribers=("sequencer", "logger"),
        description="animals detected in each top-camera frame: species, confidence, pixel box, "
        "position in base_link, arm_mount and ned",
    ),
    Topic(
        "perception/grasp",
        GraspVerdict,
        qos="log",
        publisher="perception",
        subscribers=("sequencer", "logger"),
        description="perception's final verdict on each grasp: held / missed / stone / unknown, "
        "its confidence, the change of the view between the fingers, the frames at the spot",
    ),
    Topic(
        "perception/cmd/judge_grasp",
        JudgeGrasp,
        kind="command",
        qos="command",
        reply=GraspVerdict,
        publisher="perception",
        subscribers=("sequencer",),
        description="judge a grasp in steps (reference: the empty gripper closed; gripper: "
        "closed on the target; spot: opened, the spot looked at); replies the step's verdict",
    ),
    Topic(
        "perception/servo",
        ServoOffset,
        rate_hz=5.0,
        publisher="perception",
        subscribers=("sequencer", "logger"),
        description="visual servoing, per top-camera frame while a target is set: the arm's tip "
        "(found by its fingers) and the target in the image, the target's offset from the tip "
        "(arm_mount, m)",
    ),
    Topic(
        "perception/cmd/servo",
        ServoTarget,
        kind="command",
        qos="command",
        reply=Accepted,
        publisher="perception",
        subscribers=("sequencer",),
        description="set (or clear) the target whose offset from the arm's tip perception "
        "measures on perception/servo",
    ),
]
