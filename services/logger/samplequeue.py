"""The hand-off between Zenoh's thread and the writer thread, bounded in bytes and samples.

``push`` never blocks (Zenoh's thread must never wait on the disk): when the queue is full the
sample is dropped and counted per key, and the writer's health says the disk cannot keep up.
"""

from __future__ import annotations

import threading
import time
import zlib
from collections import Counter, deque
from typing import NamedTuple


class Sample(NamedTuple):
    key: str
    encoding: str
    payload: bytes
    log_time_ns: int  # wall clock when it arrived (sim time in lockstep: shared/runtime/logtime)


def digest(key: str, payload: bytes) -> int:
    """A stable 64-bit digest of a sample (the same in every process, unlike ``hash``): a
    restarted logger tells the samples its predecessor had written from those it missed."""
    return (zlib.crc32(payload, zlib.crc32(key.encode())) << 32) | zlib.adler32(payload)


class SampleQueue:
    def __init__(self, max_bytes: int, max_samples: int) -> None:
        if max_bytes <= 0 or max_samples <= 0:
            raise ValueError("queue bounds must be > 0")
        self.max_bytes, self.max_samples = max_bytes, max_samples
        self._items: deque[Sample] = deque()
        self._arrivals: deque[int] = deque()  # wall ns: requests are ordered against these
        self._bytes = 0
        self._cond = threading.Condition(threading.Lock())
        self._waiting = False
        self.pushed = 0
        self.dropped: Counter[str] = Counter()
        self.high_water = 0.0  # the fullest it has been (0..1), reset by take_high_water

    def push(self, sample: Sample) -> bool:
        size = len(sample.payload)
        with self._cond:
            if self._bytes + size > self.max_bytes or len(self._items) >= self.max_samples:
                self.dropped[sample.key] += 1
                return False
            self._items.append(sample)
            self._arrivals.append(time.time_ns())
            self._bytes += size
            self.pushed += 1
            fill = max(self._bytes / self.max_bytes, len(self._items) / self.max_samples)
            if fill > self.high_water:
                self.high_water = fill
            if self._waiting:
                self._cond.notify()
        return True

    def pop_all(self, timeout_s: float) -> list[Sample]:
        """Everything queued; waits up to ``timeout_s`` when empty."""
        with self._cond:
            if not self._items and timeout_s > 0:
                self._waiting = True
                self._cond.wait(timeout_s)
                self._waiting = False
            items = list(self._items)
            self._items.clear()
            self._arrivals.clear()
            self._bytes = 0
        return items

    def oldest_ns(self) -> int | None:
        """The arrival (wall) time of the oldest queued sample (None when empty)."""
        with self._cond:
            return self._arrivals[0] if self._arrivals else None

    def wake(self) -> None:
        with self._cond:
            self._cond.notify()

    def fill(self) -> float:
        with self._cond:
            return max(self._bytes / self.max_bytes, len(self._items) / self.max_samples)

    def take_high_water(self) -> float:
        with self._cond:
            value, self.high_water = self.high_water, 0.0
        return value

    @property
    def dropped_total(self) -> int:
        with self._cond:
            return sum(self.dropped.values())

    def dropped_by_key(self) -> dict[str, int]:
        with self._cond:
            return dict(self.dropped)
