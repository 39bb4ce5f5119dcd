"""Shared test helpers: build a simulator, fly it, talk to it over real MAVLink."""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil

from sim.vehicle import PARAMS
from sim.vehicle.params import ParamStore
from sim.vehicle.runner import ScaledClock, SimVehicle
from sim.vehicle.simulator import SimSettings, VehicleSim, uniform_environment, world_environment
from sim.world import generate

T0 = 1_000.0


def make_sim(
    current=(0.0, 0.0, 0.0),
    seabed_m=10.0,
    world_current_mps: float | None = None,
    params: dict[str, float] | None = None,
    **settings: Any,
) -> VehicleSim:
    """A simulator at rest at the surface; ``world_current_mps`` uses sim/world's current field
    (mean, boundary layer, gusts, swings) instead of a constant one."""
    if world_current_mps is not None:
        env = world_environment(generate({"depth_m": seabed_m, "current_mps": world_current_mps}))
    else:
        env = uniform_environment(current, seabed_m)
    return VehicleSim(T0, SimSettings(**settings), env, ParamStore(params))


def fly(
    sim: VehicleSim,
    seconds: float,
    every: Callable[[], None] | None = None,
    period_s: float = 0.25,
    check: Callable[[], None] | None = None,
) -> None:
    """Advance ``seconds``, calling ``every()`` each ``period_s`` (a GCS streaming at 4 Hz) and
    ``check()`` after each period."""
    end = sim.t + seconds
    while sim.t < end - 1e-9:
        if every is not None:
            every()
        sim.step_to(min(sim.t + period_s, end))
        if check is not None:
            check()


def ready(sim: VehicleSim) -> None:
    """Past the AHRS start-up, a GCS seen."""
    fly(sim, 1.5)
    sim.autopilot.heartbeat_from(255)


def yaw_error_deg(sim: VehicleSim, target_deg: float) -> float:
    return abs(
        math.degrees(math.remainder(sim.physics.state.yaw_rad - math.radians(target_deg), math.tau))
    )


# -- over real MAVLink ---------------------------------------------------------------------
class RunningSim:
    """A SimVehicle on its own asyncio loop thread, at ``speed`` x real time."""

    def __init__(self, endpoint: str, speed: float = 10.0, **config: Any) -> None:
        self.config = PARAMS.load({"mavlink": endpoint, **config}, "<test>")
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.vehicle: SimVehicle = self.call(self._start(speed))
        self._task = asyncio.run_coroutine_threadsafe(self.vehicle.run(), self.loop)

    async def _start(self, speed: float) -> SimVehicle:
        v = SimVehicle(self.config, ScaledClock(speed))
        await v.start()
        return v

    def call(self, coro, timeout: float = 10.0) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def do(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` on the sim's loop (injections)."""

        async def wrapper() -> Any:
            return fn()

        return self.call(wrapper())

    @property
    def sim(self) -> VehicleSim:
        return self.vehicle.sim

    def close(self) -> None:
        self._task.cancel()
        self.call(self.vehicle.close())
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


class MavClient:
    """A pymavlink GCS: a reader thread keeps every message; helpers wait for conditions."""

    def __init__(self, endpoint: str, sysid: int = 255, compid: int = 190) -> None:
        self.conn = mavutil.mavlink_connection(
            endpoint, source_system=sysid, source_component=compid
        )
        self.lock = threading.Lock()
        self.messages: dict[str, list[Any]] = defaultdict(list)
        self.stamps: dict[str, list[float]] = defaultdict(list)
        self.texts: list[str] = []
        self._stop = threading.Event()
        self._heartbeat_period: float | None = None
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._beater = threading.Thread(target=self._beat, daemon=True)
        self._beater.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ConnectionError):
                time.sleep(0.05)
                continue
            if m is None:
                continue
            kind = m.get_type()
            with self.lock:
                self.messages[kind].append(m)
                self.stamps[kind].append(time.monotonic())
                if kind == "STATUSTEXT":
                    self.texts.append(m.text)

    def _beat(self) -> None:
        while not self._stop.is_set():
            if self._heartbeat_period:
                self.heartbeat()
                time.sleep(self._heartbeat_period)
            else:
                time.sleep(0.01)

    def heartbeats(self, period_wall_s: float | None) -> None:
        """Send GCS heartbeats every ``period_wall_s`` (None: stop)."""
        self._heartbeat_period = period_wall_s

    def close(self) -> None:
        self._stop.set()
        self._reader.join(2)
        self._beater.join(2)
        self.conn.close()

    # -- reading -------------------------------------------------------------------------------
    def count(self, kind: str) -> int:
        with self.lock:
            return len(self.messages[kind])

    def last(self, kind: str) -> Any:
        with self.lock:
            items = self.messages[kind]
            return items[-1] if items else None

    def wait(
        self,
        kind: str,
        pred: Callable[[Any], bool] = lambda m: True,
        timeout: float = 5.0,
        after: int | None = None,
    ) -> Any:
        """The first ``kind`` message (from index ``after``, default: arriving from now) that
        satisfies ``pred``; AssertionError on timeout."""
        start = self.count(kind) if after is None else after
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                items = self.messages[kind][start:]
            for m in items:
                if pred(m):
                    return m
            start += len(items)
            time.sleep(0.005)
        raise AssertionError(f"no {kind} matching within {timeout} s (last: {self.last(kind)})")

    def wait_text(self, fragment: str, timeout: float = 5.0) -> str:
        return self.wait("STATUSTEXT", lambda m: fragment in m.text, timeout, after=0).text

    # -- sending -------------------------------------------------------------------------------
    @property
    def mav(self) -> Any:
        return self.conn.mav

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(
            mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
        )

    def command(self, command: int, *params: float, timeout: float = 5.0) -> int:
        """COMMAND_LONG and its COMMAND_ACK's result."""
        n = self.count("COMMAND_ACK")
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout, after=n).result

    def set_param(self, name: str, value: float, timeout: float = 5.0) -> Any:
        """PARAM_SET and the PARAM_VALUE that answers it."""
        n = self.count("PARAM_VALUE")
        self.mav.param_set_send(1, 1, name.encode(), value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout, after=n)

    def read_param(self, name: str, timeout: float = 5.0) -> Any:
        n = self.count("PARAM_VALUE")
        self.mav.param_request_read_send(1, 1, name.encode(), -1)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout, after=n)

    def arm(self) -> int:
        return self.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def set_mode(self, number: int) -> int:
        return self.command(
            mavutil.mavlink.MAV_CMD_DO_SET_MODE,
            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            number,
        )

    def depth_target(self, depth_m: float) -> None:
        mask = (
            0b0000_1111_1111_1000  # only z: ignore x, y, velocities, accelerations, yaw, yaw rate
        )
        self.mav.set_position_target_global_int_send(
            0,
            1,
            1,
            mavutil.mavlink.MAV_FRAME_GLOBAL_INT,
            mask,
            0,
            0,
            -depth_m,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def heading_target(self, heading_deg: float) -> None:
        half = math.radians(heading_deg) / 2
        q = [math.cos(half), 0.0, 0.0, math.sin(half)]
        self.mav.set_attitude_target_send(
            0, 1, 1, mavutil.mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, q, 0, 0, 0, 0.5
        )

    def manual(self, x: int = 0, y: int = 0, z: int = 500, r: int = 0) -> None:
        self.mav.manual_control_send(1, x, y, z, r, 0)
