"""A test component: publishes a counter, answers ping, and ticks a timer on the service clock."""

from __future__ import annotations

from shared.bus import Reject
from shared.config import Params, param
from shared.messages import Accepted
from shared.runtime import Component
from tests.components.messages import PING, TICKS, Ping, Tick

PARAMS = Params(
    (
        param(
            "timer_hz",
            float,
            10.0,
            unit="Hz",
            min=0.1,
            max=1000.0,
            help="timer rate in service time",
        ),
        param(
            "crash_after_s", float, 0.0, unit="s", min=0.0, help="raise after this long (0: never)"
        ),
    )
)


async def run(config, bus, clock, health) -> None:
    def on_ping(req: Ping) -> Accepted:
        if req.text == "refuse":
            raise Reject("refused as asked")
        health.count("pings")
        return Accepted(detail=f"pong {req.text}")

    bus.serve(PING, on_ping)
    health.ok()
    n = 0
    start = clock.now()
    async for t in clock.every(1.0 / config.timer_hz):
        n += 1
        bus.publish(TICKS, Tick(stamp_ns=clock.now_ns(), n=n))
        if config.crash_after_s and t - start > config.crash_after_s:
            raise RuntimeError("asked to crash")


COMPONENT = Component("pinger", PARAMS, "tests.components.pinger:run")
