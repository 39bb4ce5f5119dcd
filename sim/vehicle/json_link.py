"""SITL's JSON physics backend on UDP: servo packets in, the JSON state back (thin adapter).

ArduSub SITL (``MODEL=JSON INSTANCE=N ../shared/ardusub/run``) sends a servo packet per
physics step to udp 127.0.0.1:9002+10N; ``JsonBackend`` answers each one, to the address it
came from, after stepping ``JsonPhysics`` by ``1 / frame_rate``. Nothing here reads a clock:
SITL waits for every answer, so time advances only by these steps (the lockstep).

A packet SITL re-sends (the same ``frame_count``: it waited 1 s for an answer) gets the same
answer again without a second step. Datagrams that are not servo packets are counted and logged
(at most once every 10 s) and never answered.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from shared.sitl import JSON_BASE_PORT, json_port
from sim.vehicle.json_backend import (
    FdmState,
    JsonPhysics,
    PacketError,
    decode_servos,
    encode_state,
)
from sim.vehicle.physics import BodyState
from sim.vehicle.runner import hull_from_config
from sim.vehicle.simulator import world_environment
from sim.world import generate, world_config

__all__ = ["JsonBackend", "json_port", "physics_from_config", "sitl_arguments"]
log = logging.getLogger("seapick.sim.vehicle")
BASE_PORT = JSON_BASE_PORT
LOG_EVERY_S = 10.0


def physics_from_config(config: Mapping[str, Any]) -> JsonPhysics:
    """JsonPhysics for a checked ``sim.vehicle`` config: its hull, start and seeded world."""
    world = generate(world_config(config))
    start = BodyState(
        north_m=config["start_north_m"],
        east_m=config["start_east_m"],
        down_m=config["start_depth_m"],
        yaw_rad=math.remainder(math.radians(config["start_heading_deg"]), math.tau),
    )
    return JsonPhysics(hull_from_config(config), start, world_environment(world))


class JsonBackend(asyncio.DatagramProtocol):
    """Answers SITL's servo packets on ``host:port``; ``on_step(state)`` after each new step."""

    def __init__(
        self,
        physics: JsonPhysics,
        host: str = "127.0.0.1",
        port: int = BASE_PORT,
        on_step: Callable[[FdmState], None] | None = None,
    ) -> None:
        self.physics = physics
        self.host, self.port = host, port
        self.on_step = on_step
        self.transport: asyncio.DatagramTransport | None = None
        self.counters = {"packets": 0, "resent": 0, "bad": 0}
        self.frame_rate = 0
        self.peer: tuple[str, int] | None = None
        self.last_packet_wall = 0.0
        self._last: tuple[int, bytes] | None = None  # frame_count, its answer
        self._logged_bad = -math.inf

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            await loop.create_datagram_endpoint(lambda: self, local_addr=(self.host, self.port))
        except OSError as exc:
            raise OSError(f"JSON backend: cannot bind udp {self.host}:{self.port}: {exc}") from None

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            packet = decode_servos(data)
        except PacketError as exc:
            self._bad(f"{exc} (from {addr[0]}:{addr[1]})")
            return
        self.last_packet_wall = time.monotonic()
        self.peer = addr
        if self._last is not None and self._last[0] == packet.frame_count:
            self.counters["resent"] += 1
            self._send(self._last[1], addr)
            return
        self.frame_rate = packet.frame_rate
        state = self.physics.step(packet.pwm, 1.0 / packet.frame_rate)
        reply = encode_state(state)
        self._last = (packet.frame_count, reply)
        self.counters["packets"] += 1
        self._send(reply, addr)
        if self.on_step is not None:
            self.on_step(state)

    def _send(self, reply: bytes, addr: tuple[str, int]) -> None:
        if self.transport is not None:
            self.transport.sendto(reply, addr)

    def _bad(self, reason: str) -> None:
        self.counters["bad"] += 1
        now = time.monotonic()
        if now - self._logged_bad >= LOG_EVERY_S:
            self._logged_bad = now
            log.warning("JSON backend: dropped a datagram: %s", reason)

    def connected(self, within_s: float = 2.0) -> bool:
        """SITL sent a packet within the last ``within_s`` of wall time."""
        return self.peer is not None and time.monotonic() - self.last_packet_wall <= within_s


PARM_FILE = Path(__file__).with_name("ardusub_json.parm")
EXTNAV_PARM_FILE = Path(__file__).with_name("ardusub_extnav.parm")
EXTNAV_SERIAL = "--serial5=sim:vicon:"  # SITL's external-navigation device (see that file)


def defaults_arguments(
    launcher: str | Path, *parm_files: Path, external_nav: bool = False
) -> list[str]:
    """``--defaults`` for SITL's launcher at ``launcher`` (``../shared/ardusub/run``): its own
    sub.parm, then ``parm_files``; with ``external_nav`` also ardusub_extnav.parm and its
    device (a position source, as a DVL gives a real vehicle)."""
    sub_parm = Path(launcher).resolve().with_name("sub.parm")
    if not sub_parm.exists():
        raise FileNotFoundError(f"no sub.parm next to the SITL launcher {launcher}")
    files = [sub_parm, *parm_files, *([EXTNAV_PARM_FILE] if external_nav else [])]
    return ["--defaults", ",".join(map(str, files)), *([EXTNAV_SERIAL] if external_nav else [])]


def sitl_arguments(launcher: str | Path, external_nav: bool = False) -> list[str]:
    """The extra arguments ArduSub SITL needs on this backend: ``defaults_arguments`` with
    ardusub_json.parm (rng_1 as the rangefinder). Start SITL with
    ``MODEL=JSON INSTANCE=N launcher *these``."""
    return defaults_arguments(launcher, PARM_FILE, external_nav=external_nav)
