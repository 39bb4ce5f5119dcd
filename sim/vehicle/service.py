"""The sim.vehicle component: the simulated ROV on its MAVLink endpoint, its truth on the bus.

Publishes ``sim/vehicle/truth`` and serves ``sim/vehicle/cmd/inject``; everything the vehicle
service needs goes over MAVLink, exactly as with ArduSub SITL.
"""

from __future__ import annotations

import asyncio
import contextlib

from shared.bus import Reject
from shared.clock import Clock
from shared.config import Config
from shared.messages import Accepted, SimVehicleInject, SimVehicleTruth
from shared.runtime import Health
from shared.topics import topic
from sim.vehicle.physics import RovPhysics
from sim.vehicle.runner import SimVehicle
from sim.vehicle.transport import EndpointError

TRUTH = topic("sim/vehicle/truth")
INJECT = topic("sim/vehicle/cmd/inject")


def body_truth(ph: RovPhysics, altitude_m: float, stamp_ns: int, **autopilot) -> SimVehicleTruth:
    """The truth of ``ph``'s body; ``autopilot``: the remaining fields (armed, mode, ...)."""
    s = ph.state
    return SimVehicleTruth(
        stamp_ns=stamp_ns,
        position_ned_m=(s.north_m, s.east_m, s.down_m),
        velocity_ned_m_s=s.velocity_ned(),
        yaw_rad=s.yaw_rad,
        yaw_rate_rad_s=s.yaw_rate_rad_s,
        depth_m=s.down_m,
        altitude_m=altitude_m,
        seabed_depth_m=ph.seabed_depth_m,
        bottom_contact=ph.contact,
        current_ned_m_s=ph.current_ned,
        thrust_n=list(ph.thrust_n),
        **autopilot,
    )


def truth_message(vehicle: SimVehicle, stamp_ns: int) -> SimVehicleTruth:
    sim = vehicle.sim
    ap = sim.autopilot
    return body_truth(
        sim.physics,
        sim.altitude_m(),
        stamp_ns,
        armed=bool(ap and ap.armed),
        mode=ap.mode_name if ap else "",
        autopilot_up=ap is not None,
        leak=sim.leak,
        depth_sensor_fault=sim.sensors.depth_fault,
        battery_v=sim.sensors.readings.battery_v,
    )


def apply_injection(vehicle: SimVehicle, req: SimVehicleInject) -> Accepted:
    """Act on an inject request; Reject when it asks for nothing."""
    sim, done = vehicle.sim, []
    if req.leak is not None:
        sim.set_leak(req.leak)
        done.append(f"leak={req.leak}")
    if req.depth_sensor_fault is not None:
        sim.set_depth_sensor_fault(req.depth_sensor_fault)
        done.append(f"depth_sensor_fault={req.depth_sensor_fault}")
    if req.current_ned_m_s is not None:
        sim.set_current(req.current_ned_m_s)
        done.append(f"current={req.current_ned_m_s}")
    if req.teleport_ned_m is not None:
        sim.teleport(*req.teleport_ned_m, req.teleport_yaw_rad)
        done.append(f"teleport={req.teleport_ned_m}")
    if req.mute_gcs_s is not None:
        vehicle.gcs.mute_until = sim.t + req.mute_gcs_s
        done.append(f"mute_gcs_s={req.mute_gcs_s:g}")
    if req.reboot_s is not None:
        vehicle.reboot(req.reboot_s)
        done.append(f"reboot_s={req.reboot_s:g}")
    if not done:
        raise Reject(
            "nothing to inject: set leak, depth_sensor_fault, reboot_s, mute_gcs_s, "
            "current_ned_m_s or teleport_ned_m"
        )
    return Accepted(stamp_ns=int(sim.t * 1e9), detail=", ".join(done))


async def run(config: Config, bus, clock: Clock, health: Health) -> None:
    if config.autopilot == "ardusub-sitl":  # the real firmware on the twin's physics
        from sim.vehicle import sitl_service

        await sitl_service.run(config, bus, clock, health)
        return
    try:
        vehicle = SimVehicle(config, clock)
        await vehicle.start()
    except (EndpointError, ValueError) as exc:
        health.error(str(exc))
        raise
    bus.serve(INJECT, lambda req: apply_injection(vehicle, req))

    async def publish_truth() -> None:
        async for _ in clock.every(1.0 / config.truth_rate_hz):
            bus.publish(TRUTH, truth_message(vehicle, clock.now_ns()))

    truth_task = asyncio.create_task(publish_truth())
    health.ok()

    async def report() -> None:
        bad_before, skipped_before = 0, 0.0
        while True:
            await asyncio.sleep(1.0)
            g = vehicle.gcs
            health.figures.update(
                {
                    "rtf": round(vehicle.real_time_factor(), 1),
                    "peers": vehicle.link.peer_count,
                    "sim_s": round(vehicle.sim.elapsed_s, 1),
                }
            )
            for name, n in g.counters.items():
                health.counters[name] = n
            health.counters["reboots"] = vehicle.sim.reboots
            health.counters["tcp_dropped"] = vehicle.link.dropped
            bad, bad_before = g.counters["rx_bad"] - bad_before, g.counters["rx_bad"]
            skipped, skipped_before = vehicle.skipped_s - skipped_before, vehicle.skipped_s
            health.figures["skipped_s"] = round(vehicle.skipped_s, 1)
            if bad:
                health.degraded(f"{bad} bad MAVLink frames dropped in the last second")
            elif skipped > 0:
                health.degraded(f"fell behind the clock: skipped {skipped:.1f} s of sim time")
            else:
                health.ok()

    report_task = asyncio.create_task(report())
    try:
        await vehicle.run()
    finally:
        truth_task.cancel()
        report_task.cancel()
        for task in (truth_task, report_task):
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await vehicle.close()
