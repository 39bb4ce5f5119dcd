"""The running simulated vehicle: a VehicleSim and its MAVLink endpoint on a clock.

``SimVehicle.run()`` advances the simulation to the clock's time in fixed steps (about every
2 ms of wall time), then sends the telemetry that is due; incoming MAVLink is handled as it
arrives. The clock is the component's (sim time in a simulation launch) or, standalone, a
``ScaledClock``. Used by the component (service.py) and by ``seapick sim vehicle`` (cli.py).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Mapping
from typing import Any, Protocol

from shared.security.mavlink_signing import read_key
from sim.clock.publisher import SimTime
from sim.vehicle.gcs import Channel, Gcs
from sim.vehicle.params import ParamStore
from sim.vehicle.physics import Hull
from sim.vehicle.sensors import SensorSpec
from sim.vehicle.simulator import SimSettings, VehicleSim, world_environment
from sim.vehicle.telemetry import Origin
from sim.vehicle.transport import Endpoint, Link
from sim.world import generate, world_config

log = logging.getLogger("seapick.sim.vehicle")
TICK_WALL_S = 0.002
MAX_CATCH_UP_S = 2.0  # behind by more than this (a stalled process): skip, do not simulate it


class TimeSource(Protocol):
    @property
    def speed(self) -> float: ...

    def now(self) -> float: ...

    async def sleep(self, seconds: float) -> None: ...


class ScaledClock:
    """Standalone sim time: the wall clock run ``speed`` times faster, from now."""

    def __init__(self, speed: float = 1.0) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self.speed = speed
        now_ns = time.time_ns()
        self._time = SimTime(now_ns, time.monotonic(), speed)

    def now(self) -> float:
        return self._time.at(time.monotonic()) / 1e9

    def now_ns(self) -> int:
        return self._time.at(time.monotonic())

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(seconds, 0.0) / self.speed)


def hull_from_config(config: Mapping[str, Any]) -> Hull:
    """The hull of a checked ``sim.vehicle`` config (the twin's and the JSON backend's)."""
    return Hull(
        buoyancy_n=config["buoyancy_n"],
        water_density_kg_m3=config["water_density_kg_m3"],
        friction=config.get("sand_friction", Hull.friction),
        skid_height_m=config.get("skid_height_m", Hull.skid_height_m),
    )


def build_sim(config: Mapping[str, Any], t0: float) -> tuple[VehicleSim, Gcs]:
    """The simulator and its MAVLink side for a checked ``sim.vehicle`` config section."""
    # Configured for the water it dives in (ArduSub's default is fresh water, 1.0).
    params = ParamStore({"BARO_SPECIFIC_GR": config["water_density_kg_m3"] / 1000.0})
    for name, value in dict(config["ardusub"]).items():
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not params.set(name, float(value))
        ):
            raise ValueError(
                f"ardusub: {name} = {value!r}: unknown ArduSub parameter or not a "
                f"finite number (known: {', '.join(params.names())})"
            )
    world = generate(world_config(config))
    settings = SimSettings(
        physics_rate_hz=config["physics_rate_hz"],
        seed=config["seed"],
        sensor_noise=config["sensor_noise"],
        start_ned_m=(config["start_north_m"], config["start_east_m"], config["start_depth_m"]),
        start_yaw_rad=math.radians(config["start_heading_deg"]),
        ahrs_init_s=config["ahrs_init_s"],
        pilot_input_failsafe=config["pilot_input_failsafe"],
        hull=hull_from_config(config),
        sensors=SensorSpec(
            water_density_kg_m3=config["water_density_kg_m3"], dvl_fitted=config["dvl"]
        ),
    )
    sim = VehicleSim(t0, settings, world_environment(world), params)
    origin = Origin(config["origin_lat_deg"], config["origin_lon_deg"], 0.0)
    key_file = config.get("mavlink_signing_key_file", "")
    key = read_key(key_file) if key_file else None
    return sim, Gcs(sim, origin, config["origin_delay_s"], signing_key=key)


class SimVehicle:
    def __init__(self, config: Mapping[str, Any], clock: TimeSource) -> None:
        self.clock = clock
        self.endpoint = Endpoint.parse(config["mavlink"])
        self.sim, self.gcs = build_sim(config, clock.now())
        self.drop_tcp_on_reboot = bool(config["drop_tcp_on_reboot"])
        self.link = Link(self.endpoint, self._open, self._data, self._close)
        self.wall_start = time.monotonic()
        self.skipped_s = 0.0
        self._inbound: list[tuple[Channel, bytes]] = []

    # -- the link's peers --------------------------------------------------------------------
    def _open(self, name: str, send: Any) -> Channel:
        log.info("MAVLink peer %s connected", name)
        return self.gcs.add_channel(name, send)

    def _data(self, ch: Channel, data: bytes) -> None:
        if getattr(self.clock, "lockstep", None) is not None:
            # lockstep: what the GCS sent in its phase counts at our next step, however soon
            # the datagram was read (docs/architecture.md, "Sim time")
            self._inbound.append((ch, data))
        else:
            self.gcs.receive(ch, data)

    def _close(self, ch: Channel) -> None:
        log.info("MAVLink peer %s gone", ch.name)
        self.gcs.remove_channel(ch)

    # -- life cycle --------------------------------------------------------------------------
    async def start(self) -> None:
        await self.link.start()
        log.info("simulated ArduSub on %s", self.endpoint)

    async def close(self) -> None:
        await self.link.close()

    def reboot(self, offline_s: float) -> None:
        self.sim.reboot(offline_s)
        self._follow_reboot()

    def _follow_reboot(self) -> None:
        """While the autopilot reboots, the link behaves as a process that died (if asked)."""
        rebooting = self.sim.autopilot is None
        if rebooting and self.link.accepting and self.drop_tcp_on_reboot:
            self.link.go_offline()
        elif not rebooting and not self.link.accepting:
            self.link.go_online()

    def advance(self) -> None:
        """Simulate up to the clock's time and send what is due."""
        inbound, self._inbound = self._inbound, []
        for ch, data in inbound:
            self.gcs.receive(ch, data)
        now = self.clock.now()
        if now - self.sim.t > MAX_CATCH_UP_S:
            self.skipped_s += self.sim.skip_to(now - self.sim.dt)
        self.sim.step_to(now)
        self._follow_reboot()
        self.gcs.tick()

    async def run(self) -> None:
        while True:
            await self.clock.sleep(max(self.sim.dt, TICK_WALL_S * self.clock.speed))
            self.advance()

    def real_time_factor(self) -> float:
        wall = time.monotonic() - self.wall_start
        return self.sim.elapsed_s / wall if wall > 0 else 0.0
