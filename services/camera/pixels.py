"""JPEGs from a video source for the consumers that need pixels (perception, snapshots, the
page's MJPEG fallback), decoded on a thread of their own so the video passes through untouched
and undelayed.

Every access unit must be decoded (a P-frame needs the frames before it), but only one frame per
``1 / image_fps`` of stream time is encoded as JPEG. When decoding falls behind, units are
dropped up to the next keyframe (``VideoGate``), never the passthrough's.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

from services.camera import jpeg
from services.camera.capture import Frame, VideoFrame
from services.camera.flow import NS, VideoGate
from shared.video.h264 import H264Decoder

log = logging.getLogger("seapick.camera.pixels")


class PixelTap(threading.Thread):
    def __init__(
        self, name: str, image_fps: float, quality: int, on_image: Callable[[Frame], None]
    ) -> None:
        super().__init__(name=f"decode {name}", daemon=True)
        self.period_ns = int(NS / image_fps)
        self.quality, self.on_image = quality, on_image
        self.gate = VideoGate(limit=60)
        self._queue: queue.SimpleQueue[VideoFrame | None] = queue.SimpleQueue()
        self._next_ns: int | None = None
        self.decoder = H264Decoder()
        self.decoded = 0

    def feed(self, frame: VideoFrame) -> None:
        if self.gate.admit(frame.keyframe):
            self._queue.put(frame)

    def stop(self) -> None:
        self._queue.put(None)

    def run(self) -> None:
        while (frame := self._queue.get()) is not None:
            try:
                image = self.process(frame)
                if image is not None:
                    self.on_image(image)
            except Exception:  # one bad unit must not end the tap
                log.exception("decoding a frame failed")
            finally:
                self.gate.done()

    def process(self, frame: VideoFrame) -> Frame | None:
        """Decode one access unit; the JPEG of its picture when one is due, else None."""
        t0 = time.perf_counter()
        images = self.decoder.decode(frame.data)
        self.decoded += len(images)
        if not images:
            return None
        due = self._next_ns is None or frame.stamp_ns >= self._next_ns
        if not due and frame.stamp_ns >= self._next_ns - 10 * self.period_ns:
            return None
        self._next_ns = frame.stamp_ns + self.period_ns  # (a stamp far back: the source restarted)
        img = images[-1]
        data = jpeg.encode(img, self.quality)
        ms = (time.perf_counter() - t0) * 1e3
        return Frame(frame.stamp_ns, data, img.shape[1], img.shape[0], ms)
