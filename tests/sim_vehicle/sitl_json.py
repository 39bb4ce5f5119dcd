"""Real ArduSub SITL flying on ``seapick sim vehicle --json-backend``: both real processes, a
pymavlink GCS, waits on the firmware's own (simulated) time. Skipped without ARDUSUB_SITL."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from sim.vehicle.json_link import sitl_arguments
from tests.foundation.stack import REPO, stop

LAUNCHER = os.environ.get("ARDUSUB_SITL", "")
needs_sitl = pytest.mark.skipif(
    not LAUNCHER or not Path(LAUNCHER).exists(),
    reason="ARDUSUB_SITL does not name the ArduSub SITL launcher (e.g. ../shared/ardusub/run)",
)
SPEEDUP = 5
HEARTBEAT_WALL_S = 0.2  # 1 Hz of sim time at SPEEDUP 5 (the GCS failsafe is off anyway)
ALT_HOLD, MANUAL = 2, 19


def free_instance(first: int, last: int | None = None) -> int:
    """The first SITL instance from ``first`` (up to ``last``, default ``first`` + 10) whose
    ports (tcp 5760+10N..5763+10N, udp 9002+10N) are free now: another test or developer may
    hold an instance."""
    for n in range(first, first + 10 if last is None else last):
        try:
            for kind, port in ((socket.SOCK_STREAM, 5760 + 10 * n + k) for k in range(4)):
                with socket.socket(socket.AF_INET, kind) as s:
                    s.bind(("127.0.0.1", port))
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", 9002 + 10 * n))
        except OSError:
            continue
        return n
    raise AssertionError(f"no free SITL instance in {first}..{last - 1}")


class JsonSitl:
    """The backend (``--instance N`` or the next free one, extra CLI ``backend_args``), then SITL
    on it; ``close()``
    stops both by PID. ``state`` holds what the firmware last said."""

    def __init__(self, instance: int, workdir: Path, backend_args: tuple[str, ...] = ()) -> None:
        self.instance = instance = free_instance(instance)
        self.state: dict[str, Any] = {"sim_s": 0.0, "texts": []}
        env = dict(os.environ, PYTHONPATH=str(REPO))
        self.backend = subprocess.Popen(
            [sys.executable, "-m", "shared.cli", "sim", "vehicle", "--json-backend"]
            + ["--instance", str(instance), "--quiet", *backend_args],
            env=env,
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        self.sitl: subprocess.Popen | None = None
        self.mav: Any = None
        try:
            line = self.backend.stdout.readline().decode(errors="replace")
            assert "JSON physics backend" in line, line + stop(self.backend)
            self.sitl = subprocess.Popen(
                [LAUNCHER, *sitl_arguments(LAUNCHER), "--param", "FS_GCS_ENABLE=0"],
                env=dict(
                    os.environ,
                    MODEL="JSON",
                    INSTANCE=str(instance),
                    SPEEDUP=str(SPEEDUP),
                    TMPDIR=str(workdir),
                ),
                stdout=(workdir / "sitl.out").open("w"),
                stderr=subprocess.STDOUT,
            )
            self.mav = self._connect(5760 + 10 * instance)
        except BaseException:
            self.close()
            raise
        self._last_heartbeat = 0.0

    def _connect(self, port: int, wall_s: float = 120.0) -> Any:
        deadline = time.monotonic() + wall_s
        while True:  # SITL listens once it has started; it boots once a client is connected
            try:
                socket.create_connection(("127.0.0.1", port), 1.0).close()
                break
            except OSError:
                assert self.sitl.poll() is None, "SITL exited"
                assert time.monotonic() < deadline, f"SITL never listened on tcp {port}"
                time.sleep(0.2)
        mav = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255)
        assert mav.wait_heartbeat(timeout=wall_s), "no HEARTBEAT from SITL"
        mav.mav.request_data_stream_send(1, 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 4, 1)
        return mav

    def close(self) -> None:
        if self.mav is not None:
            self.mav.close()
        for proc in (self.sitl, self.backend):
            if proc is not None:
                stop(proc)

    # -- the GCS loop ------------------------------------------------------------------------
    def pump(
        self,
        until: Callable[[], bool],
        sim_s: float,
        every: Callable[[], None] | None = None,
        wall_s: float = 600.0,
        what: str = "condition",
    ) -> None:
        """Read MAVLink (heartbeats and ``every()`` each 0.2 s of wall time) until ``until()``;
        fail after ``sim_s`` of the firmware's time or ``wall_s`` of wall time."""
        end_sim = self.state["sim_s"] + sim_s
        deadline = time.monotonic() + wall_s
        while not until():
            assert self.state["sim_s"] < end_sim, f"{what}: not within {sim_s} s of sim time"
            assert time.monotonic() < deadline, f"{what}: not within {wall_s} s of wall time"
            assert self.backend.poll() is None, "the JSON backend exited"
            now = time.monotonic()
            if now - self._last_heartbeat >= HEARTBEAT_WALL_S:
                self._last_heartbeat = now
                self.mav.mav.heartbeat_send(6, 8, 0, 0, 0)
                if every is not None:
                    every()
            msg = self.mav.recv_match(blocking=True, timeout=0.05)
            if msg is not None:
                self._note(msg)

    def _note(self, msg: Any) -> None:
        st, kind = self.state, msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            st["sim_s"] = max(st["sim_s"], msg.time_boot_ms / 1000.0)
        if kind == "HEARTBEAT" and msg.get_srcSystem() == 1:
            st["mode"] = msg.custom_mode
            st["armed"] = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "GLOBAL_POSITION_INT":
            st["depth_m"] = -msg.relative_alt / 1000.0
        elif kind == "RANGEFINDER":
            st["range_m"] = msg.distance
        elif kind == "LOCAL_POSITION_NED":
            st["local_ned"] = (msg.x, msg.y, msg.z)
        elif kind == "STATUSTEXT":
            st["texts"].append(msg.text)
        elif kind == "COMMAND_ACK":
            st[f"ack_{msg.command}"] = msg.result

    # -- commands ----------------------------------------------------------------------------
    def arm(self) -> None:
        """Arm once the pre-arm checks pass (re-asked every 2 s of sim time)."""
        ack = f"ack_{mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM}"
        asked = [-10.0]

        def ask() -> None:
            if self.state["sim_s"] - asked[0] >= 2.0:
                asked[0] = self.state["sim_s"]
                self.state.pop(ack, None)
                self.mav.mav.command_long_send(
                    1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                )

        self.pump(lambda: bool(self.state.get("armed")), 90.0, ask, what="arming")

    def set_mode(self, mode: int) -> None:
        self.pump(
            lambda: self.state.get("mode") == mode,
            10.0,
            lambda: self.mav.mav.set_mode_send(1, 1, mode),
            what=f"mode {mode}",
        )

    def depth_target(self, depth_m: float) -> Callable[[], None]:
        """Streams ALT_HOLD's depth target (SET_POSITION_TARGET_GLOBAL_INT, z only)."""
        ignore_all_but_z = 0b110111111011
        return lambda: self.mav.mav.set_position_target_global_int_send(
            0, 1, 1, 6, ignore_all_but_z, 0, 0, -depth_m, 0, 0, 0, 0, 0, 0, 0, 0
        )
