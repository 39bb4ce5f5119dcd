"""The sim clock: sim time = t0 + speed × (wall time since t0), published at a fixed wall rate.

t0 is the launch's start, so a restarted clock carries on from where time would be, never
backwards.

Paced (``pace = true``, as Gazebo's lockstep but looser): every service's loop acknowledges
the ticks it handled (``sim/clock/ack``), and time never runs more than ``max_lag_wall_s``
(times the speed, at most ``max_lag_s``) ahead of the slowest one that acknowledged within ``ack_timeout_s``. On an
overloaded machine the whole simulation slows down together, instead of a starved process
falling behind everything else (a pneumatic driver's watchdog tripping, stale telemetry);
the achieved factor is what the clock then publishes over wall time. A service silent for
longer than ``ack_timeout_s`` (killed, restarting) stops holding time back.
"""

from __future__ import annotations

import asyncio
import os
import time

import zenoh

from shared.bus import Bus
from shared.clock import WallClock
from shared.config import Config
from shared.messages import Clock, ClockAck
from shared.runtime import Health
from shared.runtime.lockstep import ENV_EPOCH, ENV_PARTICIPANTS, parse_participants
from shared.topics import CLOCK, CLOCK_ACK, CLOCK_TWINS
from sim.clock.lockstep import Barrier

# Set by the launcher: the launch's speed and start (ENV_EPOCH), shared by a restarted clock.
ENV_SPEED = "SEAPICK_SIM_SPEED"


class SimTime:
    """Pure: the sim time for a wall time (free running)."""

    def __init__(self, epoch_ns: int, wall_epoch: float, speed: float) -> None:
        self.epoch_ns, self.wall_epoch, self.speed = epoch_ns, wall_epoch, speed

    def at(self, wall: float) -> int:
        return self.epoch_ns + int((wall - self.wall_epoch) * self.speed * 1e9)


class PacedTime:
    """Pure: sim time that advances at ``speed`` but waits for the slowest acknowledger.

    ``ack(instance, stamp_ns, wall)`` records what a service has handled; ``advance(wall)``
    moves time on by ``speed`` × the wall time elapsed, capped at the oldest fresh
    acknowledgement plus ``max_lag_ns``; time never goes backwards.
    """

    def __init__(
        self,
        start_ns: int,
        wall: float,
        speed: float,
        max_lag_wall_s: float,
        ack_timeout_s: float,
        max_lag_s: float = float("inf"),
    ) -> None:
        self.now_ns, self._wall, self.speed = start_ns, wall, speed
        # the lag allowed: a wall time at the speed, but never more than max_lag_s of sim
        # time (the services' sim-time timeouts, e.g. a goto's 2 s without a position)
        self.max_lag_ns = round(min(max_lag_wall_s * speed, max_lag_s) * 1e9)
        self.ack_timeout_s = ack_timeout_s
        self.acks: dict[str, tuple[int, float]] = {}
        self.held_s = 0.0  # wall time spent waiting (a figure for `seapick status`)

    def ack(self, instance: str, stamp_ns: int, wall: float) -> None:
        self.acks[instance] = (stamp_ns, wall)

    def slowest(self, wall: float) -> tuple[str, int] | None:
        fresh = [(t, name) for name, (t, w) in self.acks.items() if wall - w <= self.ack_timeout_s]
        if not fresh:
            return None
        t, name = min(fresh)
        return name, t

    def advance(self, wall: float) -> int:
        dt = max(wall - self._wall, 0.0)
        self._wall = wall
        target = self.now_ns + round(dt * self.speed * 1e9)
        slow = self.slowest(wall)
        if slow is not None and target > slow[1] + self.max_lag_ns:
            target = max(slow[1] + self.max_lag_ns, self.now_ns)
            self.held_s += dt
        self.now_ns = max(self.now_ns, target)
        return self.now_ns


async def run(config: Config, bus: Bus, clock: WallClock, health: Health) -> None:
    speed = float(os.environ.get(ENV_SPEED, "1.0"))
    epoch_ns = int(os.environ.get(ENV_EPOCH, "0") or 0) or time.time_ns()
    if config.lockstep:
        await run_lockstep(config, bus, health, speed, epoch_ns)
        return
    free = SimTime(epoch_ns, epoch_ns / 1e9, speed)
    paced = None
    if config.pace:
        paced = PacedTime(
            free.at(time.time()),
            time.monotonic(),
            speed,
            config.max_lag_wall_s,
            config.ack_timeout_s,
            config.max_lag_s,
        )

        def on_ack(m: ClockAck) -> None:
            paced.ack(m.instance, m.stamp_ns, time.monotonic())

        bus.subscribe(CLOCK_ACK, on_ack)
    period = 1.0 / config.rate_hz
    health.ok()
    health.figures["speed"] = speed
    started_wall, started_ns = time.monotonic(), None
    async for _ in clock.every(period):
        if paced is None:
            now = free.at(time.time())
        else:
            wall = time.monotonic()
            now = paced.advance(wall)
            started_ns = now if started_ns is None else started_ns
            elapsed = wall - started_wall
            if elapsed > 1.0:
                health.figures["achieved_speed"] = round((now - started_ns) / 1e9 / elapsed, 3)
            health.figures["held_s"] = round(paced.held_s, 3)
            slow = paced.slowest(wall)
            if slow is not None:
                lag_ns = now - slow[1]
                health.figures["slowest_lag_s"] = round(lag_ns / 1e9, 3)
                if lag_ns >= paced.max_lag_ns:  # who holds time back, for `seapick status`
                    health.count(f"held_by.{slow[0]}")
        msg = Clock(stamp_ns=now, speed=speed, paused=config.start_paused, paced=paced is not None)
        bus.publish(CLOCK, msg)
        health.count("ticks")
        await asyncio.sleep(0)


async def _run_phase(
    bus: Bus,
    barrier: Barrier,
    changed: asyncio.Event,
    health: Health,
    config: Config,
    last: dict[str, str],
    msg: Clock,
) -> None:
    """Publish one phase's tick until every member (or ``msg.only``) acknowledged it."""
    key = CLOCK_TWINS if msg.phase == "sim" else CLOCK  # each phase its own key
    bus.publish(key, msg)
    held_since = time.monotonic()

    def waiting() -> list[str]:
        names = barrier.waiting(msg.tick, msg.phase)
        return [n for n in names if n == msg.only] if msg.only else names

    while names := waiting():
        changed.clear()
        try:
            await asyncio.wait_for(changed.wait(), config.republish_s)
        except TimeoutError:  # a new participant, or a lost message: again
            bus.publish(key, msg)
            for name in names:
                health.count(f"held_by.{name}")
            if time.monotonic() - held_since > config.stall_warn_s:
                health.degraded(f"time waits for {', '.join(names)}")
    health.ok()
    phase_ms = (time.monotonic() - held_since) * 1e3
    figure = f"{msg.phase}_phase_ms"  # a smoothed wall time per phase: where time goes
    health.figures[figure] = round(0.98 * health.figures.get(figure, phase_ms) + 0.02 * phase_ms, 3)
    if msg.phase in last:
        health.count(f"last.{last[msg.phase]}")


async def run_lockstep(
    config: Config, bus: Bus, health: Health, speed: float, epoch_ns: int
) -> None:
    """Tick k at t0 + k x tick_s: the sim phase, then the service phase, each published until
    all its members acknowledged it; never faster than ``speed`` x wall time (0: no limit)."""
    barrier = Barrier(parse_participants(os.environ.get(ENV_PARTICIPANTS, "")))
    loop = asyncio.get_running_loop()
    changed = asyncio.Event()

    last: dict[str, str] = {}  # phase -> who acknowledged last (who the tick waited for)

    def on_ack(m: ClockAck) -> None:
        barrier.ack(m.instance, m.tick, m.phase)
        last[m.phase] = m.instance
        changed.set()

    def on_token(sample) -> None:  # Zenoh's thread
        parts = str(sample.key_expr).split("/")
        phase, instance = parts[-2], parts[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            loop.call_soon_threadsafe(barrier.joined, instance, phase)
        else:
            loop.call_soon_threadsafe(barrier.left, instance)
        loop.call_soon_threadsafe(changed.set)

    bus.publish_in_order()  # a tick behind the data published before its barrier, never ahead
    bus.subscribe(CLOCK_ACK, on_ack)
    tokens = bus.session.liveliness().declare_subscriber(
        f"seapick/{bus.vehicle}/@lockstep/**", on_token, history=True
    )
    tick_ns = round(config.tick_s * 1e9)
    tick, now = 0, epoch_ns
    paused = config.start_paused
    health.ok()
    health.figures.update(speed=speed, tick_s=config.tick_s)
    started_wall = time.monotonic()
    try:
        while True:
            tick_wall = time.monotonic()
            for phase in ("sim", "service"):
                # tick 0: each participant starts alone, in a fixed order (see Clock.only)
                turns = barrier.members(phase) if tick == 0 else [""]
                for only in turns:
                    await _run_phase(bus, barrier, changed, health, config, last, Clock(
                        stamp_ns=now, speed=speed, paused=paused, lockstep=True, tick=tick,
                        tick_ns=tick_ns, phase=phase, only=only))  # fmt: skip
            health.count("ticks")
            elapsed = time.monotonic() - started_wall
            if elapsed > 1.0:
                health.figures["achieved_speed"] = round((now - epoch_ns) / 1e9 / elapsed, 3)
            if speed > 0:  # a ceiling, not a pace
                rest = config.tick_s / speed - (time.monotonic() - tick_wall)
                if rest > 0:
                    await asyncio.sleep(rest)
            tick += 1
            now += tick_ns
    finally:
        tokens.undeclare()
