"""Where frames come from: the ``source`` param, parsed (pure), and the OpenCV readers.

    sim                         the simulator (sim/camera/<name>/frame on the bus)
    0, /dev/video0, device:2    a V4L2 camera (index or device node)
    rtsp://..., udp://..., rtp://, http(s)://, tcp://   a network stream (OpenCV's FFmpeg)
    gst:<pipeline>              a GStreamer pipeline (only if OpenCV was built with it)
    clip.mp4, file:clip.mkv     a video file
    frames/, folder:frames      a folder of images (.jpg .jpeg .png .bmp), in name order

Pure (no OpenCV): a launch file's ``source`` is checked with it before anything starts. The
readers are in services/camera/readers.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

Kind = Literal["sim", "device", "stream", "file", "folder"]
STREAM_SCHEMES = (
    "rtsp://",
    "rtsps://",
    "rtmp://",
    "udp://",
    "rtp://",
    "tcp://",
    "http://",
    "https://",
    "srt://",
)
VIDEO_SUFFIXES = {
    ".mp4",
    ".avi",
    ".mkv",
    ".mov",
    ".webm",
    ".mjpeg",
    ".mjpg",
    ".h264",
    ".h265",
    ".ts",
    ".m4v",
}
IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}
_PREFIXES: dict[str, Kind] = {
    "device:": "device",
    "v4l2:": "device",
    "stream:": "stream",
    "file:": "file",
    "folder:": "folder",
}


class SourceError(ValueError):
    """A ``source`` value that names nothing usable."""


class SourceGone(RuntimeError):
    """The source disappeared or stopped giving frames."""


class BadFrame(RuntimeError):
    """One unreadable frame (a corrupt image file); the source itself is still there."""


@dataclass(frozen=True)
class SourceSpec:
    kind: Kind
    target: str  # device path or index, URL/pipeline, file or folder path

    def describe(self) -> str:
        return "simulator" if self.kind == "sim" else f"{self.kind} {self.target}"


def parse_source(text: str) -> SourceSpec:
    """The source a ``source`` param names (files and folders need not exist yet)."""
    raw = text.strip()
    if not raw:
        raise SourceError(
            "source is empty (use sim, a device, a URL, a video file or an image folder)"
        )
    if raw == "sim":
        return SourceSpec("sim", "")
    for prefix, kind in _PREFIXES.items():
        if raw.startswith(prefix):
            target = raw[len(prefix) :].strip()
            if not target:
                raise SourceError(f"source {raw!r}: nothing after {prefix!r}")
            if kind == "device":
                _check_device(target, raw)
            return SourceSpec(kind, target)
    if raw.startswith("gst:"):
        return SourceSpec("stream", raw)
    if raw.lower().startswith(STREAM_SCHEMES):
        return SourceSpec("stream", raw)
    if "://" in raw:
        raise SourceError(
            f"source {raw!r}: unknown URL scheme (know {', '.join(s[:-3] for s in STREAM_SCHEMES)})"
        )
    if raw.isdigit() or raw.startswith("/dev/video"):
        _check_device(raw, raw)
        return SourceSpec("device", raw)
    path = Path(raw)
    if path.is_dir():
        return SourceSpec("folder", raw)
    if path.suffix.lower() in VIDEO_SUFFIXES or path.is_file():
        return SourceSpec("file", raw)
    raise SourceError(
        f"source {raw!r}: no such file or folder (prefix it with file: or folder: "
        "if it will appear later)"
    )


def _check_device(target: str, raw: str) -> None:
    if target.isdigit():
        return
    if not target.startswith("/dev/"):
        raise SourceError(f"source {raw!r}: a device is an index (0) or a node like /dev/video0")


def source_problem(text: str) -> str | None:
    """The reason a ``source`` param is unusable, or None (the param's validate hook)."""
    try:
        parse_source(text)
    except SourceError as exc:
        return str(exc)
    return None
