"""The capture thread: open the source, read, pace, resize, JPEG-encode, hand frames over;
reopen with backoff when the source goes away.

It never blocks the service's loop: frames go to ``on_frame`` (which must be quick and
thread-safe: the service posts them to its loop, keeping only the newest), H.264 access units
to ``on_video`` (every one, in order, called on this thread: the service publishes it at
once), state changes to
``on_state``. Reads that block (a dead network stream) are bounded by OpenCV's and FFmpeg's
timeouts. The source's JPEGs and H.264 are handed over as they came.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from services.camera import jpeg
from services.camera.backoff import Backoff
from services.camera.flow import SourceClock
from services.camera.readers import Captured, Reader, open_reader
from services.camera.source import BadFrame, SourceGone, SourceSpec

log = logging.getLogger("seapick.camera.capture")

FOLDER_FPS = 10.0  # an image folder with fps = 0 plays at this rate
PRESENT_CHECK_S = 0.5


@dataclass(frozen=True)
class Frame:
    stamp_ns: int
    data: bytes  # JPEG
    width: int
    height: int
    encode_ms: float  # 0 when passed through


@dataclass(frozen=True)
class VideoFrame:
    stamp_ns: int  # the source's presentation time on the service clock
    data: bytes  # an H.264 access unit, Annex B, SPS/PPS in front of a keyframe
    keyframe: bool


class LatestSlot:
    """Hand-over of the newest frame between threads: put() replaces an untaken frame."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._frame: Frame | None = None

    def put(self, frame: Frame) -> tuple[bool, bool]:
        """Store ``frame``; returns (the slot was empty, an untaken frame was replaced)."""
        with self._lock:
            replaced = self._frame is not None
            self._frame = frame
        return not replaced, replaced

    def take(self) -> Frame | None:
        with self._lock:
            frame, self._frame = self._frame, None
        return frame


@dataclass(frozen=True)
class CaptureSettings:
    width: int = 0
    height: int = 0
    fps: float = 0.0  # 0: the source's own rate
    quality: int = 85
    loop: bool = True
    timeout_s: float = 5.0
    backoff_first_s: float = 0.5
    backoff_max_s: float = 5.0
    codec: str = "auto"
    rtsp_transport: str = "tcp"


class CaptureWorker(threading.Thread):
    def __init__(
        self,
        spec: SourceSpec,
        settings: CaptureSettings,
        clock,
        on_frame: Callable[[Frame], None],
        on_state: Callable[[bool, str], None],
        on_video: Callable[[VideoFrame], None] | None = None,
    ) -> None:
        super().__init__(name=f"capture {spec.describe()}", daemon=True)
        self.spec, self.settings, self.clock = spec, settings, clock
        self.on_frame, self.on_state, self.on_video = on_frame, on_state, on_video
        self.stamps = SourceClock()
        self.backoff = Backoff(settings.backoff_first_s, settings.backoff_max_s)
        self.reconnects = 0
        self.bad_frames = 0
        self.skipped = 0
        self.source_size = (0, 0)
        self._stop = threading.Event()

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> None:
        attempts = 0
        while not self._stop.is_set():
            try:
                reader = open_reader(
                    self.spec,
                    self.settings.width,
                    self.settings.height,
                    self.settings.fps,
                    self.settings.loop,
                    self.settings.timeout_s,
                    self.settings.codec,
                    self.settings.rtsp_transport,
                )
            except SourceGone as exc:
                self._down(str(exc))
                continue
            if attempts:
                self.reconnects += 1
            attempts += 1
            self.source_size = reader.size
            self.on_state(True, "")
            try:
                self._stream(reader)
            except SourceGone as exc:
                self._down(str(exc))
            except Exception as exc:  # an OpenCV surprise must not end the capture for good
                if self._stop.is_set():
                    return  # stopping: the bus may be closing under a unit being published
                log.exception("capture of %s failed", self.spec.describe())
                self._down(f"{type(exc).__name__}: {exc}")
            finally:
                reader.release()

    def _down(self, reason: str) -> None:
        delay = self.backoff.failed()
        self.on_state(False, f"{reason}; retrying in {delay:.1f} s")
        self._stop.wait(delay)

    def _period(self, reader: Reader) -> float:
        fps = self.settings.fps or reader.fps or (FOLDER_FPS if reader.paced else 0.0)
        return 1.0 / fps if fps > 0 else 0.0

    def _stream(self, reader: Reader) -> None:
        period = self._period(reader)
        next_t = time.monotonic()
        last_sent = -1e9
        last_check = time.monotonic()
        while not self._stop.is_set():
            if reader.paced and period:
                # files and folders play at their rate in the service's time (sim speed)
                wait = next_t - time.monotonic()
                if wait > 0 and self._stop.wait(wait):
                    return
                next_t = max(
                    next_t + period / max(self.clock.speed, 1e-3), time.monotonic() - period
                )
            try:
                captured = reader.read()
            except BadFrame as exc:
                self.bad_frames += 1
                log.warning("skipped a frame: %s", exc)
                continue
            stamp = self.clock.now_ns()
            now = time.monotonic()
            if now - last_check > PRESENT_CHECK_S:
                reader.check_present()
                last_check = now
            if captured.video is not None and self.on_video is not None:
                # every unit, unpaced by fps: a P-frame needs the frames before it
                self.on_video(VideoFrame(self.stamps.stamp(captured.pts_ns, stamp),
                                         captured.video, captured.keyframe))  # fmt: skip
                self.backoff.succeeded()
                continue
            if not reader.paced and period and now - last_sent < period * 0.98:
                self.skipped += 1  # a live source faster than the fps asked for
                continue
            last_sent = now
            try:
                out = self._encode(stamp, captured)
            except jpeg.JpegError as exc:
                self.bad_frames += 1
                log.warning("skipped a frame: %s", exc)
                continue
            self.on_frame(out)
            self.backoff.succeeded()

    def _encode(self, stamp: int, captured: Captured) -> Frame:
        s = self.settings
        frame, data = captured.image, captured.jpeg
        if data is not None:
            w, h = jpeg.jpeg_size(data)
            if jpeg.target_size(s.width, s.height, w, h) == (w, h):
                return Frame(stamp, data, w, h, 0.0)
            frame = jpeg.decode(data)
        if frame is None:
            raise jpeg.JpegError("an H.264 frame where no video is published")
        t0 = time.perf_counter()
        img = jpeg.fit(frame, s.width, s.height)
        out = jpeg.encode(img, s.quality)
        return Frame(stamp, out, img.shape[1], img.shape[0], (time.perf_counter() - t0) * 1e3)
