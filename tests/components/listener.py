"""A test component: follows pinger's ticks and pings it, reporting both on its own topic."""

from __future__ import annotations

from shared.bus import CommandFailed
from shared.config import Params, param
from shared.runtime import Component
from tests.components.messages import PING, REPORT, TICKS, Ping, Report

PARAMS = Params((param("ping_every", int, 5, min=1, help="ping pinger every N ticks received"),))


async def run(config, bus, clock, health) -> None:
    state = {"ticks": 0, "last_tick": 0}

    async def on_tick(tick) -> None:
        state["ticks"] += 1
        state["last_tick"] = tick.n
        health.count("ticks")
        if state["ticks"] % config.ping_every:
            return
        try:
            reply = await bus.arequest(PING, Ping(text=str(tick.n)), timeout=2.0)
            detail = reply.detail
        except CommandFailed as exc:
            detail = f"failed: {exc.reason}"
        bus.publish(
            REPORT,
            Report(stamp_ns=clock.now_ns(), ticks=state["ticks"], last_tick=tick.n, reply=detail),
        )

    bus.subscribe(TICKS, on_tick)
    health.ok()
    while True:
        await clock.sleep(1.0)


COMPONENT = Component("listener", PARAMS, "tests.components.listener:run")
