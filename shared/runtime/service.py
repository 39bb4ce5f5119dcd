"""Running one component: bus, clock, health at 1 Hz, logs on the bus, clean stop.

``run_component`` is what a launched process (``shared.runtime.child``) and ``seapick run``
call. SIGTERM/SIGINT cancel the component's task; it gets 1.5 s to clean up (``finally``
blocks, vent the arm, ...) and the process is gone within 2 s whatever happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from shared.bus import Bus, ZenohSettings
from shared.clock import SimClock, WallClock
from shared.config import Config
from shared.messages import Clock, ClockAck
from shared.runtime.buslog import BusLogHandler
from shared.runtime.component import Component
from shared.runtime.health import Health
from shared.runtime.lockstep import ENV_PARTICIPANTS, Participant, phase_of
from shared.topics import CLOCK, CLOCK_ACK, CLOCK_TWINS, HEALTH, LOG

log = logging.getLogger("seapick.runtime")

STOP_GRACE_S = 1.5
HARD_EXIT_S = 1.9


@dataclass(frozen=True)
class Common:
    """Settings every component of one launch shares."""

    vehicle: str = "rov1"
    zenoh: ZenohSettings = field(default_factory=ZenohSettings.from_env)
    sim_time: bool = False
    speed: float = 1.0
    launch_file: str = ""

    def to_json(self) -> dict[str, Any]:
        z = self.zenoh
        return {
            "vehicle": self.vehicle,
            "sim_time": self.sim_time,
            "speed": self.speed,
            "launch_file": self.launch_file,
            "zenoh": {
                "mode": z.mode,
                "connect": list(z.connect),
                "listen": list(z.listen),
                "config_file": z.config_file,
            },
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Common:
        z = data.get("zenoh", {})
        return cls(
            vehicle=data["vehicle"],
            sim_time=bool(data.get("sim_time")),
            speed=float(data.get("speed", 1.0)),
            launch_file=data.get("launch_file", ""),
            zenoh=ZenohSettings(
                mode=z.get("mode", "peer"),
                connect=tuple(z.get("connect", ())),
                listen=tuple(z.get("listen", ("tcp/127.0.0.1:0",))),
                config_file=z.get("config_file"),
            ),
        )


def setup_logging(name: str) -> None:
    level = os.environ.get("SEAPICK_LOG_LEVEL", "INFO").upper()
    logging.basicConfig(
        level=level,
        stream=sys.stderr,
        format=f"%(asctime)s {name} %(levelname)s %(name)s: %(message)s",
    )


ACK_PERIOD_S = 0.03  # wall time between acknowledgements of a paced clock


def make_clock(
    common: Common, component: Component, bus: Bus, instance: str = ""
) -> WallClock | SimClock:
    if not (common.sim_time and component.sim_time):
        return WallClock()
    bus.deliver_in_link_order()  # lockstep's order rule (before the clock's subscriptions)
    clock = SimClock()
    last_ack = [0.0]

    def lockstep_ack(tick: int, phase: str) -> None:
        msg = ClockAck(stamp_ns=clock.now_ns(), instance=instance, tick=tick, phase=phase)
        bus.publish(CLOCK_ACK, msg)  # type: ignore[arg-type]

    def on_clock(m: Clock) -> None:
        if m.lockstep and instance and bus.loop is not None:
            participant = clock.lockstep
            if participant is None:  # the first lockstep tick: this process takes part
                participant = Participant(
                    bus.loop, instance, phase_of(component.name), lockstep_ack
                )
                clock.lockstep = participant
                bus.enter_lockstep(participant)
                bus.declare_lockstep(participant.phase)
            participant.on_tick(m.tick, m.stamp_ns, m.phase, clock.set_lockstep_time, m.only)
            return
        clock.on_tick(m.stamp_ns, m.speed, m.paused)
        # Runs on the service's loop: a starved or blocked loop acknowledges late, and a
        # paced clock waits for it.
        now = time.monotonic()
        if m.paced and instance and now - last_ack[0] >= ACK_PERIOD_S:
            last_ack[0] = now
            bus.publish(CLOCK_ACK, ClockAck(stamp_ns=m.stamp_ns, instance=instance))

    # a twin in a lockstep launch (the launcher says so) needs only the sim phase's ticks
    twin_only = phase_of(component.name) == "sim" and os.environ.get(ENV_PARTICIPANTS)
    if not twin_only:
        bus.subscribe(CLOCK, on_clock, gated=False)
    if phase_of(component.name) == "sim":
        bus.subscribe(CLOCK_TWINS, on_clock, gated=False)
    return clock


def run_component(component: Component, instance: str, config: Config, common: Common) -> int:
    """Run until the component returns (0), fails (1) or is stopped by a signal (0)."""
    setup_logging(instance)
    try:
        return asyncio.run(_main(component, instance, config, common))
    except KeyboardInterrupt:
        return 0


async def _main(component: Component, instance: str, config: Config, common: Common) -> int:
    loop = asyncio.get_running_loop()
    bus = Bus.open(common.vehicle, instance, common.zenoh, loop=loop)
    clock = make_clock(common, component, bus, instance)
    health = Health(instance)
    handler = BusLogHandler(lambda m: bus.publish(LOG, m, service=instance), clock, logging.WARNING)
    logging.getLogger().addHandler(handler)
    bus.declare_alive()
    stopping = asyncio.Event()

    def on_signal() -> None:
        if not stopping.is_set():
            stopping.set()
            health.state = "stopping"
            # Whatever the component does, the process is gone within 2 s.
            timer = threading.Timer(HARD_EXIT_S, lambda: os._exit(0))
            timer.daemon = True
            timer.start()

    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, on_signal)

    async def publish_health() -> None:
        while True:
            extra = {
                "bus.dropped": sum(bus.dropped.values()),
                "bus.errors": bus.errors,
                "log.suppressed": handler.suppressed,
            }
            step = clock.lockstep if isinstance(clock, SimClock) else None
            if step is not None:  # where a lockstep tick's time goes (docs/architecture.md)
                health.figures["lockstep.step_ms"] = round(step.step_ms, 3)
                health.figures["lockstep.settle_rounds"] = round(step.settle_rounds, 2)
                health.figures["lockstep.late_inputs"] = step.inbox.late
            with contextlib.suppress(Exception):
                bus.publish(HEALTH, health.message(clock.now_ns(), extra), service=instance)
            await health_period()

    async def health_period() -> None:
        """1 s of wall time, but in a lockstep launch: once at start, then every second of sim
        time from the first tick, in a step (the dive log's health is the same in every run)."""
        if not (isinstance(clock, SimClock) and os.environ.get(ENV_PARTICIPANTS)):
            await asyncio.sleep(1.0)
            return
        # until this process has stepped a tick (its time is the tick's only from then on)
        while not (clock.lockstep and clock.lockstep.stamp_ns) and not stopping.is_set():
            await asyncio.sleep(0.01)
        if stopping.is_set():  # time may stand still now: "stopping" goes out on wall time
            await asyncio.sleep(1.0)
            return
        # on whole sim seconds: the same steps whenever this process noticed its first tick
        due = math.floor(clock.now()) + 1.0
        waits = {
            asyncio.ensure_future(clock.sleep_until(due)),
            asyncio.ensure_future(stopping.wait()),
        }
        _, pending = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        for p in pending:
            p.cancel()

    health_task = asyncio.create_task(publish_health())
    code = 0
    try:
        if isinstance(clock, SimClock):
            await _first(clock.wait_started(30.0), stopping)
        entry = component.load_entry()
        task = asyncio.create_task(entry(config, bus, clock, health))
        if isinstance(clock, SimClock) and clock.lockstep is not None:
            clock.lockstep.component_started()  # its start-up is the first step's work
        stop_wait = asyncio.create_task(stopping.wait())
        done, _ = await asyncio.wait({task, stop_wait}, return_when=asyncio.FIRST_COMPLETED)
        if task in done:
            stop_wait.cancel()
            exc = task.exception()
            if exc is not None:
                raise exc
        else:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, asyncio.TimeoutError, Exception):
                await asyncio.wait_for(task, STOP_GRACE_S)
    except asyncio.CancelledError:
        pass
    except Exception as exc:
        log.exception("%s failed", instance)
        health.error(f"{type(exc).__name__}: {exc}")
        with contextlib.suppress(Exception):
            bus.publish(HEALTH, health.message(clock.now_ns()), service=instance)
        code = 1
    finally:
        health_task.cancel()
        logging.getLogger().removeHandler(handler)
        bus.close()
    return code


async def _first(awaitable: Any, stopping: asyncio.Event) -> None:
    main = asyncio.ensure_future(awaitable)
    stop = asyncio.ensure_future(stopping.wait())
    done, pending = await asyncio.wait({main, stop}, return_when=asyncio.FIRST_COMPLETED)
    for p in pending:
        p.cancel()
    if main in done:
        main.result()
    else:
        raise asyncio.CancelledError
