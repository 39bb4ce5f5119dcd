"""One clock for every service: wall time, or the simulator's published time.

In simulation the ``sim.clock`` component publishes ``seapick/<vehicle>/sim/clock`` (like ROS
``/clock`` with ``use_sim_time``) at a fixed wall rate; every service follows it, so the whole
stack can run N times faster than real time. Between ticks ``SimClock`` extrapolates at the
published speed for at most ``horizon_s`` of wall time, so timers much faster than the tick
rate stay accurate, and time stops when the clock stops (pause, or the publisher gone).

Use ``await clock.sleep(s)`` and ``async for _ in clock.every(period_s)`` in service code;
``clock.now_ns()`` stamps messages. Never ``time.time()`` or ``asyncio.sleep`` for sim logic.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator
from typing import Any, Protocol

NS = 1_000_000_000


class Clock(Protocol):
    def now_ns(self) -> int: ...

    def now(self) -> float: ...

    @property
    def speed(self) -> float: ...

    def monotonic(self) -> float: ...

    async def sleep(self, seconds: float) -> None: ...

    def every(self, period_s: float) -> AsyncIterator[float]: ...


class _Timers:
    """``every`` for both clocks: fixed-rate ticks that skip, not burst, when late."""

    async def sleep_until(self, t: float) -> None:  # pragma: no cover - implemented below
        raise NotImplementedError

    def now(self) -> float:  # pragma: no cover
        raise NotImplementedError

    async def every(self, period_s: float) -> AsyncIterator[float]:
        if period_s <= 0:
            raise ValueError(f"timer period must be > 0 s, got {period_s}")
        next_t = self.now()
        while True:
            yield next_t
            next_t += period_s
            now = self.now()
            if now >= next_t + period_s:  # behind (or a coarse lockstep tick): skip missed
                next_t += period_s * ((now - next_t) // period_s)  # ticks, keep the phase
            await self.sleep_until(next_t)


class WallClock(_Timers):
    """Real time (the default, and on a real vehicle)."""

    speed = 1.0

    def now_ns(self) -> int:
        return time.time_ns()

    def now(self) -> float:
        return time.time()

    def monotonic(self) -> float:
        """For ages and timeouts that guard against a stalled process: wall time."""
        return time.monotonic()

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(seconds, 0.0))

    async def sleep_until(self, t: float) -> None:
        await asyncio.sleep(max(t - time.time(), 0.0))


class SimClock(_Timers):
    """Follows published ``Clock`` messages; feed them with ``on_tick`` (any thread)."""

    def __init__(self, horizon_s: float = 0.05) -> None:
        self._lock = threading.Lock()
        self._tick_ns = 0  # sim time of the last tick
        self._tick_wall = 0.0  # monotonic wall time it arrived
        self._speed = 1.0
        self._paused = True
        self._last_ns = 0  # never go backwards
        self._horizon = horizon_s
        self.started = threading.Event()
        self.ticks = 0
        # lockstep (shared/runtime/lockstep.py): time is the tick's, timers wait for ticks
        self.lockstep: Any = None

    @property
    def speed(self) -> float:
        return self._speed

    def on_tick(self, stamp_ns: int, speed: float, paused: bool = False) -> None:
        with self._lock:
            # extrapolate from the tick itself, never from what was extrapolated before: a
            # clock that stands still (paced, waiting for a slow service) keeps publishing the
            # same stamp, and time here must stand still with it (``now_ns`` never goes back)
            self._tick_ns = stamp_ns
            self._tick_wall = time.monotonic()
            self._speed = speed
            self._paused = paused
            self.ticks += 1
        self.started.set()

    def set_lockstep_time(self, stamp_ns: int) -> None:
        """Lockstep: time is exactly the tick's (called by the participant, on the loop)."""
        with self._lock:
            self._tick_ns = max(stamp_ns, self._last_ns)
            self._last_ns = self._tick_ns
            self.ticks += 1
        self.started.set()

    def now_ns(self) -> int:
        if self.lockstep is not None:
            return self._tick_ns
        with self._lock:
            t = self._tick_ns
            if not self._paused and self.ticks:
                dt = min(time.monotonic() - self._tick_wall, self._horizon)
                t += int(dt * self._speed * NS)
            if t < self._last_ns:
                t = self._last_ns
            self._last_ns = t
            return t

    def now(self) -> float:
        return self.now_ns() / NS

    def monotonic(self) -> float:
        """For ages and timeouts that guard against a stalled process: wall time, except in
        lockstep, where a stalled process stalls time for everyone (and the dive must not
        depend on how fast the machine is): sim time."""
        return self.now() if self.lockstep is not None else time.monotonic()

    async def wait_started(self, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.started.is_set():
            if time.monotonic() > deadline:
                raise TimeoutError("no sim clock published (is sim.clock running?)")
            await asyncio.sleep(0.01)

    async def sleep(self, seconds: float) -> None:
        await self.sleep_until(self.now() + max(seconds, 0.0))

    async def sleep_until(self, t: float) -> None:
        target_ns = int(t * NS)
        if self.lockstep is not None:
            if target_ns <= self._tick_ns + 1_000:  # float seconds: due within 1 us is due
                return
            fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
            self.lockstep.timers.add(target_ns, fut)
            await fut
            return
        while True:
            remaining = target_ns - self.now_ns()
            if remaining <= 0:
                return
            speed = self._speed if not self._paused else 0.0
            wall = remaining / NS / speed if speed > 0 else self._horizon
            await asyncio.sleep(min(wall, self._horizon))
