"""H.264 for the surface page: the recent access units of each camera and the order a viewer
gets them in (pure asyncio, no I/O; the page server sends them over a WebSocket).

Unlike a JPEG, an access unit cannot be skipped on its own: a P-frame needs every frame since
the keyframe before it. A viewer gets every unit in order while it keeps up; one more than
``max_lag`` units behind (a slow link or a slow browser: the socket's send waits) skips to the
newest keyframe it has not had, or, when there is none yet, drops the units up to the next
keyframe. A new viewer starts at the newest keyframe.

The page's binary message per unit: ``HEADER`` (flags: bit 0 keyframe; the unit's timestamp
in microseconds as a float64, big-endian) and the Annex B bytes.
"""

from __future__ import annotations

import asyncio
import struct
from collections import deque
from dataclasses import dataclass

from shared.video.annexb import is_keyframe

HEADER = struct.Struct(">Bd")
KEYFRAME = 0x01


@dataclass(frozen=True)
class Unit:
    data: bytes  # Annex B
    keyframe: bool
    stamp_us: float
    n: int  # the hub's count for its camera, from 1

    def message(self) -> bytes:
        return HEADER.pack(KEYFRAME if self.keyframe else 0, self.stamp_us) + self.data


@dataclass
class Cursor:
    """Where one viewer is in a camera's stream."""

    last: int = 0  # the unit it had last (0: none yet)
    sent: int = 0
    skipped: int = 0  # units it never got (it fell behind, or joined between keyframes)
    synced: bool = False  # it had a keyframe and every unit since


class VideoHub:
    """The last ``keep`` access units of each camera, and a wake-up for the viewers."""

    def __init__(self, keep: int = 90, max_lag: int = 15) -> None:
        if not 0 < max_lag < keep:
            raise ValueError(f"max_lag {max_lag} must be in 1..keep-1 (keep {keep})")
        self.keep, self.max_lag = keep, max_lag
        self._units: dict[str, deque[Unit]] = {}
        self._events: dict[str, asyncio.Event] = {}
        self._n: dict[str, int] = {}

    def cameras(self) -> list[str]:
        return sorted(self._units)

    def put(self, camera: str, data: bytes, stamp_ns: int) -> Unit:
        n = self._n.get(camera, 0) + 1
        self._n[camera] = n
        unit = Unit(data, is_keyframe(data), stamp_ns / 1e3, n)
        self._units.setdefault(camera, deque(maxlen=self.keep)).append(unit)
        event = self._events.pop(camera, None)
        if event is not None:
            event.set()
        return unit

    def pick(self, camera: str, cursor: Cursor) -> Unit | None:
        """The unit this viewer gets next if it is here already (None: wait for more)."""
        units = self._units.get(camera)
        if not units or units[-1].n <= cursor.last:
            return None
        first, newest = units[0].n, units[-1].n
        following = cursor.last + 1
        if cursor.synced and following >= first and newest - cursor.last <= self.max_lag:
            return units[following - first]
        # new, behind, or its next unit is gone: the newest keyframe it has not had
        for unit in reversed(units):
            if unit.n <= cursor.last:
                break
            if unit.keyframe:
                return unit
        return None  # none since: it waits for the next one (pick skips the units before it)

    async def next(self, camera: str, cursor: Cursor) -> Unit:
        while True:
            unit = self.pick(camera, cursor)
            if unit is not None:
                cursor.skipped += unit.n - cursor.last - 1 if cursor.last else 0
                cursor.synced = True
                cursor.last = unit.n
                cursor.sent += 1
                return unit
            await self._events.setdefault(camera, asyncio.Event()).wait()
