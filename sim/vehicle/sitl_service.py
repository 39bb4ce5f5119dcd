"""The sim.vehicle component with ``autopilot = "ardusub-sitl"``: the real firmware in the loop.

sim.vehicle starts ArduSub SITL (its child; ``sitl_launcher`` or $ARDUSUB_SITL, instance
``sitl_instance``) on the JSON physics backend and steps it in lockstep (sitl_lockstep.py):
each wake-up (every tick in lockstep) the firmware runs up to the clock's time on the twin's
hull, seabed and current. It publishes what the twin publishes (``sim/vehicle/truth``) and
serves ``sim/vehicle/cmd/inject`` for what physics can do (current, teleport); the autopilot
side (MAVLink on tcp 127.0.0.1:5760+10N, parameters, failsafes) is the firmware's.
"""

from __future__ import annotations

import asyncio
import shutil
import tempfile
import time
from pathlib import Path

from shared.bus import Reject
from shared.clock import Clock
from shared.config import Config
from shared.messages import Accepted, SimVehicleInject, SimVehicleTruth
from shared.runtime import Health
from shared.sitl import resolve_launcher
from shared.topics import topic
from sim.vehicle.json_backend import JsonPhysics
from sim.vehicle.json_link import physics_from_config
from sim.vehicle.service import body_truth
from sim.vehicle.sitl_lockstep import SitlExchange, SitlProcess

TRUTH = topic("sim/vehicle/truth")
INJECT = topic("sim/vehicle/cmd/inject")
WAKE_S = 0.01  # sim time between wake-ups when not in lockstep (in lockstep: every tick)


def sitl_truth(physics: JsonPhysics, stamp_ns: int, up: bool) -> SimVehicleTruth:
    """The truth of the firmware's vehicle; arming and mode are the firmware's (MAVLink only)."""
    return body_truth(
        physics.physics, physics.altitude_m(), stamp_ns, armed=False, mode="", autopilot_up=up
    )


def apply_injection(physics: JsonPhysics, req: SimVehicleInject) -> Accepted:
    """What the physics can do (current, teleport); the firmware's faults are refused."""
    unsupported = [
        name
        for name in ("leak", "depth_sensor_fault", "reboot_s", "mute_gcs_s")
        if getattr(req, name) is not None
    ]
    if unsupported:
        raise Reject(
            f"not with the ardusub-sitl autopilot: {', '.join(unsupported)} (the firmware's "
            "own; only current_ned_m_s and teleport_ned_m)"
        )
    done = []
    if req.current_ned_m_s is not None:
        physics.set_current(req.current_ned_m_s)
        done.append(f"current={req.current_ned_m_s}")
    if req.teleport_ned_m is not None:
        s = physics.physics.state
        s.north_m, s.east_m, s.down_m = req.teleport_ned_m
        if req.teleport_yaw_rad is not None:
            s.yaw_rad = req.teleport_yaw_rad
        s.surge_m_s = s.sway_m_s = s.heave_m_s = s.yaw_rate_rad_s = 0.0
        physics.set_current(physics.current_override)
        done.append(f"teleport={req.teleport_ned_m}")
    if not done:
        raise Reject("nothing to inject: set current_ned_m_s or teleport_ned_m")
    return Accepted(stamp_ns=int(physics.t * 1e9), detail=", ".join(done))


async def run(config: Config, bus, clock: Clock, health: Health) -> None:
    try:
        launcher = resolve_launcher(config.sitl_launcher)
        physics = physics_from_config(config)
    except (OSError, ValueError) as exc:
        health.error(str(exc))
        raise
    workdir = Path(tempfile.mkdtemp(prefix=f"seapick-sitl-{config.sitl_instance}-"))
    sitl = SitlProcess(launcher, config, workdir)
    exchange: SitlExchange | None = None
    try:
        exchange = SitlExchange(
            physics, sitl.json_port, alive=sitl.status, expect_first=sitl.gcs_connected
        )
        sitl.start()
        bus.serve(INJECT, lambda req: apply_injection(physics, req))
        health.ok()
        await _loop(config, bus, clock, health, physics, exchange, sitl)
    finally:
        sitl.stop()
        if exchange is not None:
            exchange.close()
        shutil.rmtree(workdir, ignore_errors=True)


async def _loop(config, bus, clock, health, physics, exchange, sitl) -> None:
    loop = asyncio.get_running_loop()
    period_ns = int(1e9 / config.truth_rate_hz)
    next_truth_ns = clock.now_ns()
    report_at, wall0 = time.monotonic(), time.monotonic()
    while True:
        await clock.sleep(WAKE_S)
        now_ns = clock.now_ns()
        # in an executor job: the lockstep step waits for it (the loop stays free for signals)
        await loop.run_in_executor(None, exchange.step, now_ns)
        if now_ns >= next_truth_ns:
            bus.publish(TRUTH, sitl_truth(physics, now_ns, exchange.booted))
            next_truth_ns += period_ns
            if next_truth_ns <= now_ns:  # behind (a coarse tick): skip the missed ones
                next_truth_ns = now_ns + period_ns
        if time.monotonic() - report_at >= 1.0:
            report_at = time.monotonic()
            _report(health, physics, exchange, sitl, report_at - wall0)


def _report(health, physics, exchange, sitl, wall_s: float) -> None:
    health.figures.update(
        {
            "rtf": round(physics.t / wall_s, 1) if wall_s > 0 else 0.0,
            "sim_s": round(physics.t, 1),
            "skipped_s": 0.0,
            "frame_rate_hz": exchange.frame_rate,
        }
    )
    health.counters.update({f"sitl.{k}": v for k, v in exchange.counters.items()})
    health.counters["sitl.pid"] = sitl.pid
    if not exchange.booted:
        health.degraded("waiting for ArduSub SITL to boot (it waits for a GCS on serial0)")
    elif exchange.counters["bad"]:
        health.degraded(f"{exchange.counters['bad']} bad datagrams on the JSON port")
    else:
        health.ok()
