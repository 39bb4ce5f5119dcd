"""The sim clock: sim time = t0 + speed × (wall time since t0), published at a fixed wall rate.

t0 is the launch's start, so a restarted clock carries on from where time would be, never
backwards.
"""

from __future__ import annotations

import asyncio
import os
import time

from shared.bus import Bus
from shared.clock import WallClock
from shared.config import Config
from shared.messages import Clock
from shared.runtime import Health
from shared.topics import CLOCK

# Set by the launcher: the launch's speed and start, shared by a restarted clock.
ENV_EPOCH = "SEAPICK_SIM_EPOCH_NS"
ENV_SPEED = "SEAPICK_SIM_SPEED"


class SimTime:
    """Pure: the sim time for a wall time."""

    def __init__(self, epoch_ns: int, wall_epoch: float, speed: float) -> None:
        self.epoch_ns, self.wall_epoch, self.speed = epoch_ns, wall_epoch, speed

    def at(self, wall: float) -> int:
        return self.epoch_ns + int((wall - self.wall_epoch) * self.speed * 1e9)


async def run(config: Config, bus: Bus, clock: WallClock, health: Health) -> None:
    speed = float(os.environ.get(ENV_SPEED, "1.0"))
    epoch_ns = int(os.environ.get(ENV_EPOCH, "0") or 0) or time.time_ns()
    sim = SimTime(epoch_ns, epoch_ns / 1e9, speed)
    period = 1.0 / config.rate_hz
    health.ok()
    health.figures["speed"] = speed
    async for _ in clock.every(period):
        now = sim.at(time.time())
        bus.publish(CLOCK, Clock(stamp_ns=now, speed=speed, paused=config.start_paused))
        health.count("ticks")
        await asyncio.sleep(0)
