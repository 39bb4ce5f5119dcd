"""The sequencer and an autopilot that is still booting (ArduSub SITL: CRITICAL for its first
seconds, then arming refused by its pre-arm checks), over a real bus: the stack is not ready
while a failsafe is active, and a refused arm is asked again until it is accepted."""

from __future__ import annotations

import asyncio
import time

from services.sequencer.rov import Rov
from services.sequencer.settings import Settings
from shared.bus import Reject
from shared.clock import WallClock
from shared.messages import Accepted, VehicleTelemetry
from shared.topics import topic
from tests.foundation.stack import wait_for

TELEMETRY = topic("vehicle/telemetry")


def test_not_ready_while_a_failsafe_is_active_and_a_refused_arm_is_asked_again(bus_factory):
    vehicle = bus_factory("vehicle")
    rov = Rov(bus_factory("sequencer"), WallClock(), Settings.defaults())
    booting = VehicleTelemetry(stamp_ns=1, link="connected", failsafe=["unknown"])
    wait_for(
        lambda: (vehicle.publish(TELEMETRY, booting), rov.telemetry)[1] is not None,
        20,
        interval=0.02,
    )
    assert "without an active failsafe (now: unknown)" in rov.missing(False, False)
    ready = VehicleTelemetry(stamp_ns=2, link="connected")
    wait_for(
        lambda: (vehicle.publish(TELEMETRY, ready), rov.missing(False, False))[1] == "",
        20,
        interval=0.02,
    )

    asked: list[float] = []

    def arm(_req):
        asked.append(time.monotonic())
        if len(asked) < 3:
            raise Reject("COMMAND_ACK result MAV_RESULT_FAILED for arm (Arm: Battery 1 unhealthy)")
        return Accepted(stamp_ns=3, detail="armed")

    vehicle.serve(topic("vehicle/cmd/arm"), arm)
    asyncio.run(asyncio.wait_for(rov._arm(), 30.0))
    assert len(asked) == 3 and asked[2] - asked[1] >= 0.9  # once a second


def test_the_mission_starts_only_once_the_stack_was_ready_for_the_settle_time(bus_factory):
    """ArduSub flickers CRITICAL for its first ~3 s of uptime: one clear report is not ready."""
    rov = Rov(bus_factory("sequencer"), WallClock(), Settings.defaults(ready_settle_s=0.5))
    ok = VehicleTelemetry(stamp_ns=1, link="connected")
    flicker = VehicleTelemetry(stamp_ns=2, link="connected", failsafe=["unknown"])

    async def scenario() -> tuple[float, float]:
        rov.vehicle.telemetry = ok
        waiting = asyncio.create_task(rov.wait_ready(30.0, False, False))
        await asyncio.sleep(0.2)
        rov.vehicle.telemetry = flicker
        await asyncio.sleep(0.2)
        rov.vehicle.telemetry = ok
        clear = time.monotonic()
        await waiting
        return clear, time.monotonic()

    clear, started = asyncio.run(scenario())
    assert started - clear >= 0.5 - 0.11  # a whole settle time after the flicker (0.1 s polls)
