"""The sequencer service: load the mission, wait for the stack, run it, report the result.

A mission that cannot be loaded (file, line, reason) or a stack that never becomes ready ends
as a ``failed`` summary rather than a crash loop; the service then keeps answering with its
summary until it is stopped.
"""

from __future__ import annotations

import asyncio
import contextlib

from services.sequencer.checks import MissionError
from services.sequencer.host import MissionHost
from services.sequencer.loader import MissionFileError, load_mission
from services.sequencer.plan import Limits
from services.sequencer.settings import Settings
from shared.config import Config


async def run(config: Config, bus, clock, health) -> None:
    settings = Settings.from_config(config)
    host = MissionHost(bus, clock, settings, config.mission)
    republish = asyncio.create_task(host.publish_summary_forever())
    states = asyncio.create_task(_publish_states(host, clock, config.state_rate_hz, health))
    try:
        try:
            mission = load_mission(config.mission, Limits(max_depth_m=settings.max_depth_m))
        except MissionFileError as exc:
            health.error(str(exc))
            await host.fail_before_start(f"mission file: {exc}")
            await asyncio.Event().wait()
        host.mission_name = mission.path
        if not config.autostart:
            health.ok()
            await asyncio.Event().wait()
        health.degraded("waiting for the vehicle and the manipulator")
        try:
            await host.rov.wait_ready(
                config.ready_timeout_s, settings.require_manipulator, settings.require_perception
            )
        except MissionError as exc:
            health.error(str(exc))
            await host.fail_before_start(str(exc))
            await asyncio.Event().wait()
        health.ok()
        summary = await host.run(mission)
        health.figures["placed"] = summary.placed
        health.figures["success_rate"] = summary.success_rate
        if summary.outcome != "completed":
            health.degraded(f"mission {summary.outcome}: {summary.reason}")
        await asyncio.Event().wait()
    finally:
        for task in (republish, states):
            task.cancel()
        if not host.runtime.final:  # stopped mid-mission: the arm holds still
            with contextlib.suppress(Exception):
                await asyncio.wait_for(host.rov.arm.stop("sequencer stopped"), 1.0)


async def _publish_states(host: MissionHost, clock, rate_hz: float, health) -> None:
    async for _ in clock.every(1.0 / rate_hz):
        host._publish_state()
        c = host.runtime.record.counts
        health.figures.update(seen=c.seen, picked=c.picked, placed=c.placed)
