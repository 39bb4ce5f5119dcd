"""Topics of the camera domain: rows of the topic table (see shared/topics/table.py).

One camera service per camera; ``{camera}`` is its ``name`` param (``top``, ``side``).
"""

from shared.messages import CameraCalibration, CameraInfo, CompressedImage, CompressedVideo, Empty
from shared.topics.table import Topic

TOPICS: list[Topic] = [
    Topic(
        "camera/{camera}/image",
        CompressedImage,
        qos="video",
        rate_hz=30.0,
        publisher="camera",
        subscribers=("sequencer", "logger", "teleop", "foxglove"),
        description="JPEG frames with a sequence number (the source's own JPEGs untouched; from "
        "a video source decoded at image_fps); DROP + low priority: a slow reader "
        "loses frames, never delays the camera or commands",
    ),
    Topic(
        "camera/{camera}/video",
        CompressedVideo,
        qos="video",
        rate_hz=30.0,
        publisher="camera",
        subscribers=("logger", "teleop", "foxglove"),
        description="H.264 as the source sent it (Annex B, one access unit per message, SPS/PPS "
        "with every keyframe, stamps from the source); only for a video source",
    ),
    Topic(
        "camera/{camera}/calibration",
        CameraCalibration,
        qos="telemetry",
        rate_hz=1.0,
        publisher="camera",
        subscribers=("sequencer", "logger", "foxglove"),
        description="pinhole intrinsics of the published frames (the mission places targets "
        "with them)",
    ),
    Topic(
        "camera/{camera}/info",
        Empty,
        kind="command",
        qos="command",
        reply=CameraInfo,
        publisher="camera",
        subscribers=("seapick camera list",),
        description="source, resolution, rate, connection state and counters of one camera",
        access="query",
    ),
    Topic(
        "camera/{camera}/snapshot",
        Empty,
        kind="command",
        qos="command",
        reply=CompressedImage,
        publisher="camera",
        subscribers=("seapick camera snapshot",),
        description="the newest frame, full quality (rejected while no frame has arrived)",
        access="query",
    ),
]
