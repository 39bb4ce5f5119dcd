"""Reading a source: V4L2 devices and GStreamer pipelines through cv2.VideoCapture, image
folders through cv2.imdecode, streams and files through PyAV (services/camera/avreader.py).

A reader's ``read()`` returns a ``Captured``: a BGR image, the source's own JPEG bytes (a
folder of JPEGs, a V4L2 camera's MJPEG, an MJPEG stream or file) or an H.264 access unit, so
what the source compressed passes through without decoding or re-encoding. It raises
``SourceGone`` when the source has disappeared (unplugged, deleted, stream ended), ``BadFrame``
for one unreadable image.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from services.camera.jpeg import JpegError, jpeg_size
from services.camera.source import BadFrame, SourceError, SourceGone, SourceSpec
from shared.video.annexb import BitstreamError, ParameterSets

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}


@dataclass(frozen=True)
class Captured:
    """One frame as the source gave it: exactly one of ``image``, ``jpeg``, ``video``."""

    image: np.ndarray | None = None  # BGR pixels (decoded here)
    jpeg: bytes | None = None  # the source's JPEG, byte for byte
    video: bytes | None = None  # an H.264 access unit, Annex B, SPS/PPS before a keyframe
    keyframe: bool = False
    pts_ns: int | None = None  # the source's own time of the frame (video)


class Reader:
    """A source being read; ``size`` is (width, height) once known, ``fps`` its own rate (0:
    unknown), ``paced`` whether frames must be paced here (files, folders)."""

    size: tuple[int, int] = (0, 0)
    fps: float = 0.0
    paced: bool = False

    def read(self) -> Captured:
        raise NotImplementedError

    def check_present(self) -> None:
        """Raise SourceGone when the source has vanished though reads may still succeed."""

    def release(self) -> None:
        pass


class CaptureReader(Reader):
    """cv2.VideoCapture: V4L2 devices and GStreamer pipelines.

    A device is asked for MJPG (``codec = "h264"``: H264, as the BlueROV2's low-light USB camera
    gives it); when the driver agrees, ``CAP_PROP_CONVERT_RGB`` off makes OpenCV return each
    buffer as the driver filled it (a JPEG, an Annex B access unit), which passes through, with
    the driver's capture time (``CAP_PROP_POS_MSEC``) for H.264.
    """

    def __init__(
        self,
        spec: SourceSpec,
        width: int,
        height: int,
        fps: float,
        loop: bool,
        timeout_s: float,
        codec: str = "auto",
    ) -> None:
        self.spec, self.loop = spec, loop
        if spec.kind == "device" and not spec.target.isdigit() and not os.path.exists(spec.target):
            raise SourceGone(f"no device {spec.target} (unplugged?)")
        self.cap = self._open(spec, timeout_s)
        if not self.cap.isOpened():
            self.cap.release()
            raise SourceGone(f"OpenCV cannot open {spec.describe()}")
        self.raw = ""  # "MJPG" / "H264": the driver's buffers as they are
        self.params = ParameterSets()
        if spec.kind == "device":
            asked = "H264" if codec == "h264" else "MJPG"
            self.cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*asked))
            if width > 0 and height > 0:
                self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
                self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            if fps > 0:
                self.cap.set(cv2.CAP_PROP_FPS, fps)
            got = fourcc(self.cap.get(cv2.CAP_PROP_FOURCC))
            if got in ("MJPG", "H264") and self.cap.set(cv2.CAP_PROP_CONVERT_RGB, 0):
                self.raw = got  # no decode here, and no encode when publishing
        self.size = (
            int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
        own = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = own if 0.0 < own < 1000.0 else 0.0

    @staticmethod
    def _open(spec: SourceSpec, timeout_s: float) -> cv2.VideoCapture:
        if spec.kind == "device":
            target: int | str = int(spec.target) if spec.target.isdigit() else spec.target
            return cv2.VideoCapture(target, cv2.CAP_V4L2)
        return cv2.VideoCapture(spec.target[4:], cv2.CAP_GSTREAMER)  # gst:<pipeline>

    def read(self) -> Captured:
        ok, frame = self.cap.read()
        if not (ok and frame is not None):
            raise SourceGone(f"{self.spec.describe()} gave no frame")
        if not self.raw:
            return Captured(image=frame)
        data = frame.tobytes()
        try:
            if self.raw == "H264":
                unit, key = self.params.ensure(data)
                pts_ns = int(self.cap.get(cv2.CAP_PROP_POS_MSEC) * 1e6) or None
                return Captured(video=unit, keyframe=key, pts_ns=pts_ns)
            jpeg_size(data)
        except (JpegError, BitstreamError) as exc:
            raise BadFrame(f"{self.spec.describe()}: {exc}") from None
        return Captured(jpeg=data)

    def check_present(self) -> None:
        check_present(self.spec)

    def release(self) -> None:
        self.cap.release()


class FolderReader(Reader):
    """The images of a folder in name order, again from the first after the last."""

    paced = True

    def __init__(self, spec: SourceSpec, loop: bool) -> None:
        self.spec, self.loop = spec, loop
        self.files = self._list()
        self.index = 0
        first = self._load(self.files[0])
        self.size = jpeg_size(first.jpeg) if first.jpeg is not None else first.image.shape[1::-1]

    def _list(self) -> list[Path]:
        folder = Path(self.spec.target)
        try:
            files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        except OSError as exc:
            raise SourceGone(f"image folder {folder}: {exc.strerror or exc}") from None
        if not files:
            raise SourceGone(f"image folder {folder} has no .jpg/.png/.bmp images")
        return files

    def _load(self, path: Path) -> Captured:
        """A JPEG as its bytes (decoded only if it must be resized), other images decoded."""
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SourceGone(f"image {path}: {exc.strerror or exc}") from None
        if path.suffix.lower() in (".jpg", ".jpeg"):
            try:
                jpeg_size(data)
            except JpegError as exc:
                raise BadFrame(f"image {path}: {exc}") from None
            return Captured(jpeg=data)
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise BadFrame(f"image {path} is not an image OpenCV can read")
        return Captured(image=img)

    def read(self) -> Captured:
        if self.index >= len(self.files):
            if not self.loop:
                raise SourceGone(f"image folder {self.spec.target}: no more images")
            self.files, self.index = self._list(), 0
        path = self.files[self.index]
        self.index += 1
        return self._load(path)

    def check_present(self) -> None:
        if not os.path.isdir(self.spec.target):
            raise SourceGone(f"image folder {self.spec.target} disappeared")


def check_present(spec: SourceSpec) -> None:
    """Raise SourceGone when a file or device node has vanished (reads may not notice)."""
    path = spec.target
    is_path = spec.kind == "file" or (spec.kind == "device" and not path.isdigit())
    if is_path and not os.path.exists(path):
        raise SourceGone(f"{spec.describe()} disappeared")


def fourcc(value: float) -> str:
    """OpenCV's CAP_PROP_FOURCC as its four characters."""
    code = int(value)
    return "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4))


def open_reader(
    spec: SourceSpec,
    width: int = 0,
    height: int = 0,
    fps: float = 0.0,
    loop: bool = True,
    timeout_s: float = 5.0,
    codec: str = "auto",
    rtsp_transport: str = "tcp",
) -> Reader:
    """Open a non-sim source; raises SourceGone when it is not there (yet).

    ``codec``: ``auto`` passes the source's JPEG or H.264 through; ``jpeg`` decodes H.264 (the
    frames are then encoded as JPEG); ``h264`` also asks a V4L2 device for H.264.
    """
    if spec.kind == "folder":
        return FolderReader(spec, loop)
    if spec.kind == "sim":
        raise SourceError("the sim source is read from the bus, not opened")
    if spec.kind == "device" or spec.target.startswith("gst:"):
        return CaptureReader(spec, width, height, fps, loop, timeout_s, codec)
    from services.camera.avreader import AvReader

    return AvReader(spec, width, height, fps, loop, timeout_s, codec, rtsp_transport)
