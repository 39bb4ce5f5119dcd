"""Topics of the logger domain: rows of the topic table (see shared/topics/table.py)."""

from shared.messages import DiveReply, DiveRequest, LoggerStatus
from shared.topics.table import Topic

TOPICS: list[Topic] = [
    Topic(
        "logger/status",
        LoggerStatus,
        qos="log",
        rate_hz=1.0,
        publisher="logger",
        subscribers=("teleop", "status"),
        description="dive recorder: recording or not, dive id, part, counts, drops, queue fill",
        access="report",
    ),
    Topic(
        "logger/dive",
        DiveRequest,
        kind="command",
        qos="command",
        reply=DiveReply,
        publisher="logger",
        subscribers=("sequencer", "teleop"),
        description="start/stop a dive by hand or start a new file part (trigger = command or any)",
        access="control",
    ),
]
