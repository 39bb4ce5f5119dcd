"""A stream of stamped messages the mission waits on (pure asyncio, on the service clock):
the newest kept, ``next(after_ns)`` the first stamped after a time."""

from __future__ import annotations

import asyncio
from collections import deque
from typing import Any


class Stream:
    def __init__(self, clock: Any, maxlen: int = 50) -> None:
        self.clock = clock
        self.messages: deque = deque(maxlen=maxlen)
        self._event = asyncio.Event()

    def append(self, msg: Any) -> None:
        self.messages.append(msg)
        self._event.set()
        self._event = asyncio.Event()

    async def next(self, after_ns: int, timeout_s: float = 2.0) -> Any:
        """The first message stamped after ``after_ns`` (None if none within ``timeout_s`` of
        service time)."""
        deadline = max(self.clock.now(), after_ns / 1e9) + timeout_s
        while True:
            for msg in self.messages:
                if msg.stamp_ns > after_ns:
                    return msg
            remaining = deadline - self.clock.now()
            if remaining <= 0:
                return None
            waiter = asyncio.ensure_future(self._event.wait())
            sleeper = asyncio.ensure_future(self.clock.sleep(min(remaining, 0.5)))
            try:
                await asyncio.wait({waiter, sleeper}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                waiter.cancel()
                sleeper.cancel()
