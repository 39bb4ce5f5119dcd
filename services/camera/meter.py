"""Frame statistics for health: rate over a sliding window, drops, mean encode time (pure;
times are passed in, so tests drive it). Thread-safe: a video source's units are counted on
the capture thread, health reads it on the service's loop."""

from __future__ import annotations

import threading
from collections import deque


class FrameMeter:
    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._times: deque[float] = deque()
        self._encode: deque[float] = deque(maxlen=30)
        self.frames = 0
        self.drops = 0
        self._last: float | None = None
        self._lock = threading.Lock()

    def frame(self, now_s: float, encode_ms: float | None = None) -> None:
        with self._lock:
            self.frames += 1
            self._last = now_s
            self._times.append(now_s)
            if encode_ms is not None:
                self._encode.append(encode_ms)
            self._trim(now_s)

    def dropped(self, n: int = 1) -> None:
        with self._lock:
            self.drops += n

    def fps(self, now_s: float) -> float:
        """Frames per second over the last window (0 when fewer than two frames in it)."""
        with self._lock:
            self._trim(now_s)
            if len(self._times) < 2:
                return 0.0
            span = self._times[-1] - self._times[0]
            return (len(self._times) - 1) / span if span > 0 else 0.0

    def encode_ms(self) -> float:
        with self._lock:
            return sum(self._encode) / len(self._encode) if self._encode else 0.0

    def last_frame_age(self, now_s: float) -> float | None:
        """Seconds since the last frame (None: no frame yet)."""
        return None if self._last is None else now_s - self._last

    def _trim(self, now_s: float) -> None:
        while self._times and now_s - self._times[0] > self.window_s:
            self._times.popleft()
