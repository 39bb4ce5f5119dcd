"""``seapick log export DIVE --video CAMERA -o FILE.mp4``: a camera's recorded H.264 as an MP4,
not re-encoded.

The camera's ``foxglove.CompressedVideo`` channel (``camera/<name>/video``, JSON with the data
in base64, as Foxglove plays it) is remuxed frame for frame with the recorded stamps as
presentation times; the units before the first keyframe cannot be decoded and are left out
(counted).
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass
from pathlib import Path

import av

from services.logger.frames import camera_topics
from services.logger.logfile import DiveLog
from shared.video.annexb import BitstreamError, is_keyframe
from shared.video.mp4 import Mp4Writer

VIDEO_SCHEMA = "foxglove.CompressedVideo"


def video_topics(log: DiveLog, camera: str) -> list[str]:
    """The CompressedVideo topics of a camera (by name, or a topic glob with ``/`` in it)."""
    glob = camera if "/" in camera or "*" in camera else ""
    return camera_topics(log, "" if glob else camera, glob, VIDEO_SCHEMA)


@dataclass(frozen=True)
class VideoResult:
    output: Path
    topic: str
    logged: int  # CompressedVideo messages in the log (in the window)
    frames: int  # written
    before_keyframe: int  # left out: nothing to decode them from
    bad: int  # not a CompressedVideo, or not H.264
    size: tuple[int, int]
    duration_s: float


def export_video(
    log: DiveLog,
    output: Path,
    camera: str,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> VideoResult:
    topics = video_topics(log, camera)
    if not topics:
        have = sorted(t for t, c in log.channels().items() if c.schema_name == VIDEO_SCHEMA)
        raise ValueError(
            f"no H.264 video of camera {camera!r} in this log "
            f"(video topics: {', '.join(have) or 'none'}; JPEG cameras: seapick log frames)"
        )
    if len(topics) > 1:
        raise ValueError(f"camera {camera!r} matches {', '.join(topics)}: give one topic")
    try:
        return _remux(log, output, topics[0], start_ns, end_ns)
    except av.FFmpegError as exc:
        raise ValueError(f"{output}: {exc}") from None


def _remux(
    log: DiveLog, output: Path, topic: str, start_ns: int | None, end_ns: int | None
) -> VideoResult:
    topics = [topic]
    logged = skipped = bad = 0
    first = last = None
    with Mp4Writer(output) as out:
        for m in log.messages(set(topics), start_ns, end_ns):
            logged += 1
            try:
                doc = m.json()
                if doc.get("format") != "h264":
                    raise ValueError(f"format {doc.get('format')!r}")
                data = base64.b64decode(doc["data"], validate=True)
                key = is_keyframe(data)
            except (ValueError, KeyError, TypeError, binascii.Error, BitstreamError):
                bad += 1
                continue
            stamp = m.publish_time_ns or m.log_time_ns
            if out.add(data, key, stamp):
                first = stamp if first is None else first
                last = stamp
            else:
                skipped += 1
        frames, size = out.frames, out.size
    if not frames:
        output.unlink(missing_ok=True)
        raise ValueError(f"{topics[0]}: {logged} messages and no keyframe to start the MP4 at")
    return VideoResult(output, topics[0], logged, frames, skipped, bad, size, (last - first) / 1e9)
