"""Pure pieces of the video flow: stamps from the source's clock, and a hand-over that may
drop video only where a decoder can start again (pure: times are passed in)."""

from __future__ import annotations

import threading

NS = 1_000_000_000


class SourceClock:
    """Frame stamps from the source's own presentation times, on the service clock.

    A stamp is the source's time plus an offset: frames keep the source's spacing exactly (what
    a player and an MP4 need), not the jitter of their arrival. The offset is the smallest
    transit seen (a stamp is never later than the frame's arrival: a burst, such as FFmpeg's
    probing hands over, pulls it down); it is set anew when the source's time jumps back (a
    file played from the top, a restarted stream) or a frame arrives more than ``resync_s``
    after its stamp (the source's clock drifts, the link stalled).
    """

    def __init__(self, resync_s: float = 1.0) -> None:
        self.resync_ns = int(resync_s * NS)
        self._offset: int | None = None
        self._last_pts: int | None = None
        self.resyncs = 0

    def stamp(self, pts_ns: int | None, now_ns: int) -> int:
        if pts_ns is None:
            return now_ns
        back = self._last_pts is not None and pts_ns <= self._last_pts
        self._last_pts = pts_ns
        if self._offset is not None and not back:
            stamp = pts_ns + self._offset
            if stamp > now_ns:  # earlier than any frame before: less transit
                self._offset = now_ns - pts_ns
                return now_ns
            if now_ns - stamp <= self.resync_ns:
                return stamp
            self.resyncs += 1
        self._offset = now_ns - pts_ns
        return now_ns


class VideoGate:
    """Access units waiting for the loop: at most ``limit``; past it, units are dropped until
    the next keyframe (a decoder cannot use the frames after a hole before one)."""

    def __init__(self, limit: int = 30) -> None:
        self.limit = limit
        self.pending = 0
        self.dropped = 0
        self._waiting_key = False
        self._lock = threading.Lock()  # admit on the producer's thread, done on the consumer's

    def admit(self, keyframe: bool) -> bool:
        """Whether to hand this unit over (call ``done`` when it has been handled)."""
        with self._lock:
            if keyframe and self.pending < self.limit:
                self._waiting_key = False
            if self._waiting_key or self.pending >= self.limit:
                self._waiting_key = True
                self.dropped += 1
                return False
            self.pending += 1
            return True

    def done(self) -> None:
        with self._lock:
            self.pending = max(self.pending - 1, 0)
