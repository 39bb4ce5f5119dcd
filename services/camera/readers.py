"""Reading a source with OpenCV: devices, streams and files through cv2.VideoCapture, image
folders through cv2.imdecode.

A reader's ``read()`` returns ``(frame, jpeg)``: a BGR image, or (a folder of JPEGs) the file's
JPEG bytes, so they can pass through without decoding or re-encoding. It raises ``SourceGone``
when the source has disappeared (unplugged, deleted, stream ended), ``BadFrame`` for one
unreadable image.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from services.camera.jpeg import JpegError, jpeg_size
from services.camera.source import BadFrame, SourceError, SourceGone, SourceSpec

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}


class Reader:
    """A source being read; ``size`` is (width, height) once known, ``fps`` its own rate (0:
    unknown), ``paced`` whether frames must be paced here (files, folders)."""

    size: tuple[int, int] = (0, 0)
    fps: float = 0.0
    paced: bool = False

    def read(self) -> tuple[np.ndarray | None, bytes | None]:
        raise NotImplementedError

    def check_present(self) -> None:
        """Raise SourceGone when the source has vanished though reads may still succeed."""

    def release(self) -> None:
        pass


class CaptureReader(Reader):
    """cv2.VideoCapture: devices, streams, files."""

    def __init__(
        self, spec: SourceSpec, width: int, height: int, fps: float, loop: bool, timeout_s: float
    ) -> None:
        self.spec, self.loop = spec, loop
        self.paced = spec.kind == "file"
        if spec.kind == "file" and not os.path.isfile(spec.target):
            raise SourceGone(f"no video file {spec.target}")
        if spec.kind == "device" and not spec.target.isdigit() and not os.path.exists(spec.target):
            raise SourceGone(f"no device {spec.target} (unplugged?)")
        self.cap = self._open(spec, timeout_s)
        if not self.cap.isOpened():
            self.cap.release()
            raise SourceGone(f"OpenCV cannot open {spec.describe()}")
        if spec.kind == "device":
            self.cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))
            if width > 0 and height > 0:
                self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
                self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            if fps > 0:
                self.cap.set(cv2.CAP_PROP_FPS, fps)
        self.size = (
            int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
        own = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = own if 0.0 < own < 1000.0 else 0.0

    @staticmethod
    def _open(spec: SourceSpec, timeout_s: float) -> cv2.VideoCapture:
        ms = int(timeout_s * 1000)
        if spec.kind == "device":
            target: int | str = int(spec.target) if spec.target.isdigit() else spec.target
            return cv2.VideoCapture(target, cv2.CAP_V4L2)
        if spec.kind == "stream" and spec.target.startswith("gst:"):
            return cv2.VideoCapture(spec.target[4:], cv2.CAP_GSTREAMER)
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]
        return cv2.VideoCapture(spec.target, cv2.CAP_FFMPEG, params)

    def read(self) -> tuple[np.ndarray | None, bytes | None]:
        ok, frame = self.cap.read()
        if ok and frame is not None:
            return frame, None
        if self.spec.kind == "file" and self.loop and os.path.isfile(self.spec.target):
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)  # end of the clip: from the top
            ok, frame = self.cap.read()
            if ok and frame is not None:
                return frame, None
        raise SourceGone(f"{self.spec.describe()} gave no frame")

    def check_present(self) -> None:
        """Raise SourceGone when a file or device node has vanished (read() may not notice)."""
        path = self.spec.target
        is_path = self.spec.kind == "file" or (self.spec.kind == "device" and not path.isdigit())
        if is_path and not os.path.exists(path):
            raise SourceGone(f"{self.spec.describe()} disappeared")

    def release(self) -> None:
        self.cap.release()


class FolderReader(Reader):
    """The images of a folder in name order, again from the first after the last."""

    paced = True

    def __init__(self, spec: SourceSpec, loop: bool) -> None:
        self.spec, self.loop = spec, loop
        self.files = self._list()
        self.index = 0
        frame, jpeg = self._load(self.files[0])
        self.size = jpeg_size(jpeg) if jpeg is not None else (frame.shape[1], frame.shape[0])

    def _list(self) -> list[Path]:
        folder = Path(self.spec.target)
        try:
            files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        except OSError as exc:
            raise SourceGone(f"image folder {folder}: {exc.strerror or exc}") from None
        if not files:
            raise SourceGone(f"image folder {folder} has no .jpg/.png/.bmp images")
        return files

    def _load(self, path: Path) -> tuple[np.ndarray | None, bytes | None]:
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
            return None, data
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise BadFrame(f"image {path} is not an image OpenCV can read")
        return img, None

    def read(self) -> tuple[np.ndarray | None, bytes | None]:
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


def open_reader(
    spec: SourceSpec,
    width: int = 0,
    height: int = 0,
    fps: float = 0.0,
    loop: bool = True,
    timeout_s: float = 5.0,
) -> Reader:
    """Open a non-sim source; raises SourceGone when it is not there (yet)."""
    if spec.kind == "folder":
        return FolderReader(spec, loop)
    if spec.kind == "sim":
        raise SourceError("the sim source is read from the bus, not opened")
    return CaptureReader(spec, width, height, fps, loop, timeout_s)
