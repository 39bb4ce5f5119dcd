"""The mission API: what mission scripts and outside tests use (docs/mission.md).

A mission script is a file with ``async def mission(rov)``; the sequencer service (or
``seapick mission run FILE``) calls it with a ``Rov``. To drive a live stack from your own
code, ``connect`` gives you one::

    from services.sequencer.api import connect

    async with connect("rov1") as rov:
        await rov.dive(to_depth=2.0)
        await rov.surface()

Everything here works the same on the real vehicle and in the simulator.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from collections.abc import AsyncIterator

from services.sequencer.checks import MissionError
from services.sequencer.odometry import Basket
from services.sequencer.rov import Rov
from services.sequencer.runtime import Aborted, StepTimeout
from services.sequencer.search import Area
from services.sequencer.settings import Settings
from services.sequencer.tracker import Target
from shared.bus import Bus, ZenohSettings
from shared.clock import SimClock, WallClock
from shared.topics import CLOCK

__all__ = [
    "Aborted",
    "Area",
    "Basket",
    "MissionError",
    "Rov",
    "Settings",
    "StepTimeout",
    "Target",
    "connect",
    "detect_clock",
]


async def detect_clock(bus: Bus, wait_s: float = 1.5) -> WallClock | SimClock:
    """The sim clock if ``sim/clock`` is published on this network, else wall time."""
    clock = SimClock()
    sub = bus.subscribe(CLOCK, lambda m: clock.on_tick(m.stamp_ns, m.speed, m.paused))
    try:
        await clock.wait_started(wait_s)
    except TimeoutError:
        sub.close()
        return WallClock()
    return clock


@contextlib.asynccontextmanager
async def connect(
    vehicle: str = "rov1",
    zenoh: ZenohSettings | None = None,
    settings: Settings | None = None,
    ready_timeout_s: float = 30.0,
    require_manipulator: bool = True,
    name: str = "",
) -> AsyncIterator[Rov]:
    """A ``Rov`` on a live stack: joins its Zenoh network (``SEAPICK_ZENOH_CONNECT`` by
    default), follows its clock, and waits until the vehicle (and arm) report."""
    loop = asyncio.get_running_loop()
    bus = Bus.open(
        vehicle, name or f"mission-api-{os.getpid()}", zenoh or ZenohSettings.from_env(), loop=loop
    )
    try:
        clock = await detect_clock(bus)
        rov = Rov(bus, clock, settings or Settings.defaults())
        if ready_timeout_s > 0:
            await rov.wait_ready(ready_timeout_s, require_manipulator)
        yield rov
    finally:
        bus.close()
