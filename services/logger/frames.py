"""``seapick log frames``: a camera's frames out of a dive log, as JPEG files or an MP4.

The camera is found by name (``top`` matches a foxglove.CompressedImage topic with a ``top``
key segment, e.g. ``seapick/rov1/camera/top/image``) or by an explicit topic glob. JPEG frames
are written as they were recorded (no re-encoding) with an ``index.csv`` of their times.
"""

from __future__ import annotations

import base64
import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.logger.logfile import DiveLog
from services.logger.selection import select

IMAGE_SCHEMA = "foxglove.CompressedImage"
_EXT = {"jpeg": "jpg", "png": "png", "webp": "webp", "avif": "avif"}


def camera_topics(
    log: DiveLog, camera: str = "", topic_glob: str = "", schema: str = IMAGE_SCHEMA
) -> list[str]:
    channels = log.channels()
    images = {t for t, c in channels.items() if c.schema_name == schema}
    if topic_glob:
        found = select(images, (topic_glob,))
    else:
        found = {t for t in images if camera in t.split("/")}
        # the camera service's own topic first (the sim's raw frames are the same pictures)
        service = {t for t in found if "/camera/" in t and "/sim/" not in t}
        found = service or found
    return sorted(found)


@dataclass(frozen=True)
class FramesResult:
    output: Path
    topic: str
    frames: int
    skipped: int
    fps: float


def export_frames(
    log: DiveLog,
    output: Path,
    camera: str = "",
    topic_glob: str = "",
    mp4: bool = False,
    fps: float = 0.0,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> FramesResult:
    topics = camera_topics(log, camera, topic_glob)
    if not topics:
        have = sorted(t for t, c in log.channels().items() if c.schema_name == IMAGE_SCHEMA)
        raise ValueError(
            f"no camera {camera or topic_glob!r} in this log "
            f"(image topics: {', '.join(have) or 'none'})"
        )
    if len(topics) > 1:
        raise ValueError(
            f"camera {camera!r} matches several topics ({', '.join(topics)}): give --topic"
        )
    topic = topics[0]
    if mp4:
        return _mp4(log, topic, output, fps, start_ns, end_ns)
    output.mkdir(parents=True, exist_ok=True)
    frames = skipped = 0
    times: list[int] = []
    with open(output / "index.csv", "w", newline="") as index:
        w = csv.writer(index)
        w.writerow(["file", "log_time_ns", "publish_time_ns", "sequence"])
        for m in log.messages({topic}, start_ns, end_ns):
            try:
                doc = m.json()
                data = base64.b64decode(doc["data"])
                ext = _EXT[doc.get("format", "jpeg")]
            except (ValueError, KeyError, TypeError):
                skipped += 1
                continue
            seq = int(doc.get("sequence", frames))
            name = f"{frames:06d}_{seq}.{ext}"
            (output / name).write_bytes(data)
            w.writerow([name, m.log_time_ns, m.publish_time_ns, seq])
            times.append(m.log_time_ns)
            frames += 1
    return FramesResult(output, topic, frames, skipped, _rate(times))


def _rate(times: list[int]) -> float:
    if len(times) < 2:
        return 0.0
    return float(1e9 / np.median(np.diff(np.asarray(times, dtype=np.int64))))


def _mp4(log: DiveLog, topic: str, output: Path, fps: float, start_ns, end_ns) -> FramesResult:
    import cv2

    if fps <= 0:  # the recorded rate, from a first pass over the times
        fps = _rate([m.log_time_ns for m in log.messages({topic}, start_ns, end_ns)]) or 10.0
    output.parent.mkdir(parents=True, exist_ok=True)
    writer = None
    frames = skipped = 0
    size = (0, 0)
    try:
        for m in log.messages({topic}, start_ns, end_ns):
            try:
                data = base64.b64decode(m.json()["data"])
            except (ValueError, KeyError, TypeError):
                skipped += 1
                continue
            image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if image is None:
                skipped += 1
                continue
            if writer is None:
                size = (image.shape[1], image.shape[0])
                writer = cv2.VideoWriter(str(output), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
                if not writer.isOpened():
                    raise ValueError(f"OpenCV cannot write {output} (mp4v codec)")
            if (image.shape[1], image.shape[0]) != size:
                image = cv2.resize(image, size)
            writer.write(image)
            frames += 1
    finally:
        if writer is not None:
            writer.release()
    if frames == 0:
        raise ValueError(f"no decodable frame on {topic}")
    return FramesResult(output, topic, frames, skipped, fps)
