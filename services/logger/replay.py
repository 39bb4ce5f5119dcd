"""Replaying a dive log onto Zenoh: the timing core (no Zenoh here; replay_cli.py wires it).

``Timeline`` maps a message's log time (when the logger received it) to the wall time it is due:
``wall = anchor_wall + (log - anchor_log) / rate``. Every pause, resume, rate change or step
re-anchors at the current position, so position never jumps, and deadlines are absolute, so
timing errors never add up over a long replay. The player sleeps on a condition until
``SPIN_NS`` before a message is due and spins the rest.

Where the lateness went (tests/bench/replay.py, a log with both cameras' frames): the timeline
was anchored before the reader thread had opened the file and decompressed its first chunk, so
the first messages were all due before they could be read, up to ~200 ms (the p99 and max the
replay printed); the player now waits until the reader is ``READY_ITEMS`` ahead (or done), at
the start and at every loop, and anchors then. Reading and decompressing stay on their own
thread, bounded in bytes (``Prefetch``); publishers are declared once per key.

With ``--clock`` the player's position also drives a published ``sim/clock``: in a log of a
simulation, the recorded clock gives sim time for each log time (interpolated); in a log of a
real dive, sim time is the log time itself.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from services.logger.logfile import LogMessage
from shared.topics import TOPICS

NS = 1_000_000_000
RATE_MIN, RATE_MAX = 0.1, 50.0
SPIN_NS = 1_000_000  # spin this close to a deadline (timer wake-ups are coarser under load)
READY_ITEMS = 256  # messages read ahead before the timeline starts (or the whole pass)
RATE_STEPS = (0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 4.0, 5.0, 10.0, 20.0, 50.0)


def check_rate(rate: float) -> float:
    if not RATE_MIN <= rate <= RATE_MAX:
        raise ValueError(f"rate {rate:g} is outside {RATE_MIN:g}..{RATE_MAX:g}")
    return rate


def next_rate(rate: float, faster: bool) -> float:
    """The next step up or down the rate ladder (↑/↓)."""
    if faster:
        return next((r for r in RATE_STEPS if r > rate + 1e-9), RATE_MAX)
    return next((r for r in reversed(RATE_STEPS) if r < rate - 1e-9), RATE_MIN)


class Timeline:
    """Log time <-> wall time at a rate, pausable. Not thread-safe on its own (Player locks)."""

    def __init__(
        self,
        start_log_ns: int,
        rate: float = 1.0,
        paused: bool = False,
        now_ns: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self._now = now_ns
        self.rate = check_rate(rate)
        self.paused = paused
        self.anchor_log = start_log_ns
        self.anchor_wall = now_ns()

    def position(self) -> int:
        """The log time the replay is at now."""
        if self.paused:
            return self.anchor_log
        return self.anchor_log + int((self._now() - self.anchor_wall) * self.rate)

    def due_wall(self, log_ns: int) -> int:
        return self.anchor_wall + int((log_ns - self.anchor_log) / self.rate)

    def _reanchor(self, log_ns: int | None = None) -> None:
        self.anchor_log = self.position() if log_ns is None else log_ns
        self.anchor_wall = self._now()

    def pause(self) -> None:
        if not self.paused:
            self._reanchor()
            self.paused = True

    def resume(self) -> None:
        if self.paused:
            self._reanchor(self.anchor_log)
            self.paused = False

    def set_rate(self, rate: float) -> None:
        self._reanchor()
        self.rate = check_rate(rate)

    def seek(self, log_ns: int) -> None:
        """Jump to a log time (a step while paused, or the start of a loop)."""
        self._reanchor(log_ns)


class ClockMap:
    """Sim time for a log time, from the recorded ``sim/clock`` (identity when there is none)."""

    def __init__(self, log_ns: list[int], stamp_ns: list[int], speeds: list[float]) -> None:
        self._log = np.asarray(log_ns, dtype=np.float64)
        self._stamp = np.asarray(stamp_ns, dtype=np.float64)
        self._speed = np.asarray(speeds, dtype=np.float64)

    @property
    def recorded(self) -> bool:
        return len(self._log) >= 2

    def stamp(self, log_ns: int) -> int:
        if not self.recorded:
            return log_ns
        # interpolate inside, extrapolate at the recorded speed outside
        if log_ns < self._log[0]:
            return int(self._stamp[0] - (self._log[0] - log_ns) * self._speed[0])
        if log_ns > self._log[-1]:
            return int(self._stamp[-1] + (log_ns - self._log[-1]) * self._speed[-1])
        return int(np.interp(log_ns, self._log, self._stamp))

    def speed(self, log_ns: int) -> float:
        if not self.recorded:
            return 1.0
        i = int(np.clip(np.searchsorted(self._log, log_ns), 0, len(self._log) - 1))
        return float(self._speed[i])


def qos_class(key: str) -> str:
    """The QoS class of a seapick key from the topic table (``log`` for other keys)."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != "seapick":
        return "log"
    rel = parts[2:]
    for t in TOPICS:
        pat = t.pattern().split("/")
        if len(pat) == len(rel) and all(p == "*" or p == r for p, r in zip(pat, rel, strict=True)):
            return t.qos
    return "log"


class Prefetch:
    """Reads messages ahead on a thread, bounded in bytes, so decompressing a chunk never
    delays a message that is due. ``None`` marks the end of one pass.

    Once full, the reader waits until the player has drained it below half (hysteresis): it
    then reads in bursts, not one message per message taken, which would wake it and hand it
    the GIL for every message the player publishes."""

    def __init__(
        self,
        passes: Callable[[], Iterator[LogMessage]],
        loop: bool,
        max_bytes: int = 64 << 20,
        max_items: int = 50_000,
    ) -> None:
        self._passes, self.loop = passes, loop
        self._max_bytes, self._max_items = max_bytes, max_items
        self._items: deque[LogMessage | None] = deque()
        self._bytes = 0
        lock = threading.Lock()
        self._filled = threading.Condition(lock)  # the player waits for items
        self._drained = threading.Condition(lock)  # the reader waits for room
        self._reader_waits = False
        self._closed = False
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="replay-read", daemon=True)
        self._thread.start()

    def _full(self, size: int) -> bool:
        return bool(self._items) and (
            self._bytes + size > self._max_bytes or len(self._items) >= self._max_items
        )

    def _low(self) -> bool:
        return self._bytes <= self._max_bytes // 2 and len(self._items) <= self._max_items // 2

    def _put(self, item: LogMessage | None) -> bool:
        size = len(item.data) if item is not None else 0
        with self._drained:
            if not self._closed and self._full(size):
                self._reader_waits = True
                while not self._closed and not self._low():
                    self._drained.wait(0.1)
                self._reader_waits = False
            if self._closed:
                return False
            self._items.append(item)
            self._bytes += size
            self._filled.notify_all()
        return True

    def _run(self) -> None:
        try:
            while True:
                for m in self._passes():
                    if not self._put(m):
                        return
                if not self._put(None) or not self.loop:
                    return
        except BaseException as exc:  # surfaced to the player
            self.error = exc
            with self._filled:
                self._filled.notify_all()

    def wait_ready(self, items: int = READY_ITEMS, timeout_s: float = 10.0) -> None:
        """Until ``items`` messages (or the end of a pass, or as many bytes as it may hold) are
        read ahead, the reader failed or ``timeout_s`` passed."""
        deadline = time.monotonic() + timeout_s
        with self._filled:
            while (
                len(self._items) < items
                and None not in self._items
                and self._bytes < self._max_bytes // 2
                and not self._reader_waits
                and self.error is None
                and self._thread.is_alive()
                and (left := deadline - time.monotonic()) > 0
            ):
                self._filled.wait(min(left, 0.1))

    def get(self, timeout_s: float = 0.5) -> LogMessage | None | bool:
        """The next message, None at the end of a pass, False on timeout."""
        with self._filled:
            if not self._items:
                self._filled.wait(timeout_s)
            if not self._items:
                if self.error is not None:
                    raise self.error
                return False
            item = self._items.popleft()
            self._bytes -= len(item.data) if item is not None else 0
            if self._reader_waits and self._low():
                self._drained.notify()
            return item

    def close(self) -> None:
        with self._filled:
            self._closed = True
            self._drained.notify_all()
            self._filled.notify_all()


@dataclass
class ReplayStats:
    published: int = 0
    loops: int = 0
    lateness_ns: list[int] = field(default_factory=list)  # actual - due, for timed messages

    def lateness_ms(self) -> dict[str, float]:
        if not self.lateness_ns:
            return {}
        a = np.asarray(self.lateness_ns, dtype=np.float64) / 1e6
        return {
            "median": float(np.median(a)),
            "p99": float(np.percentile(a, 99)),
            "max": float(a.max()),
        }


class Player:
    """Publishes messages at their due times; controlled from other threads."""

    def __init__(
        self,
        prefetch: Prefetch,
        timeline: Timeline,
        start_ns: int,
        publish: Callable[[LogMessage], None],
        end_ns: int,
    ) -> None:
        self.prefetch, self.timeline = prefetch, timeline
        self.start_ns, self.end_ns = start_ns, end_ns
        self._publish = publish
        self._cond = threading.Condition()
        self._steps = 0
        self._quit = False
        self._ready = False  # until the reader is ahead the position stays where it starts
        self.stats = ReplayStats()
        self.done = threading.Event()

    # -- control ------------------------------------------------------------------------
    def toggle(self) -> None:
        with self._cond:
            if not self._ready:  # the timeline has not started: it stays at its position
                self.timeline.seek(self.timeline.anchor_log)
            (self.timeline.resume if self.timeline.paused else self.timeline.pause)()
            self._cond.notify_all()

    def step(self) -> None:
        """→: publish the next message now (while paused)."""
        with self._cond:
            if self.timeline.paused:
                self._steps += 1
                self._cond.notify_all()

    def change_rate(self, faster: bool) -> float:
        with self._cond:
            self.timeline.set_rate(next_rate(self.timeline.rate, faster))
            self._cond.notify_all()
            return self.timeline.rate

    def quit(self) -> None:
        with self._cond:
            self._quit = True
            self._cond.notify_all()

    def _position(self) -> int:
        pos = self.timeline.position() if self._ready else self.timeline.anchor_log
        return min(max(pos, self.start_ns), self.end_ns)

    def position(self) -> int:
        with self._cond:
            return self._position()

    def state(self) -> tuple[int, float, bool]:
        with self._cond:
            return self._position(), self.timeline.rate, self.timeline.paused

    # -- the publishing thread ------------------------------------------------------------
    def _start_when_ready(self) -> None:
        """Anchor the timeline at its position once the reader is ahead (position unchanged)."""
        with self._cond:
            self._ready = False
        self.prefetch.wait_ready()
        with self._cond:
            if not self.timeline.paused:
                self.timeline.seek(self.timeline.anchor_log)
            self._ready = True

    def run(self) -> None:
        try:
            self._start_when_ready()
            while not self._quit:
                item = self.prefetch.get()
                if item is False:
                    continue
                if item is None:  # end of a pass: loop (the prefetch restarts) or finish
                    if not self.prefetch.loop:
                        break
                    with self._cond:
                        self.timeline.seek(self.start_ns)
                    self.stats.loops += 1
                    self._start_when_ready()
                    continue
                assert isinstance(item, LogMessage)
                due = self._wait_until_due(item)
                if due is None:
                    break
                sent = time.monotonic_ns()
                self._publish(item)
                self.stats.published += 1
                if due >= 0:
                    self.stats.lateness_ns.append(sent - due)
        finally:
            self.prefetch.close()
            self.done.set()

    def _wait_until_due(self, m: LogMessage) -> int | None:
        """Block until ``m`` is due; its due wall time (-1 for a step), None on quit."""
        with self._cond:
            while True:
                if self._quit:
                    return None
                if self.timeline.paused:
                    if self._steps:
                        self._steps -= 1
                        self.timeline.seek(m.log_time_ns)
                        return -1
                    self._cond.wait(0.2)
                    continue
                due = self.timeline.due_wall(m.log_time_ns)
                left = due - time.monotonic_ns()
                if left <= SPIN_NS:
                    break
                self._cond.wait(min((left - SPIN_NS) / NS, 0.2))
        while time.monotonic_ns() < due:  # the last millisecond (the GIL switches every 0.2 ms)
            pass
        return due
