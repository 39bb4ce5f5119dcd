"""ArduSub SITL as sim.vehicle's autopilot: SITL a child process, its physics stepped per tick.

In ``autopilot = "ardusub-sitl"`` mode sim.vehicle is SITL's JSON physics backend and stays the
lockstep participant of the sim phase (docs/architecture.md, "Lockstep"): in its step for tick
k (time t_k) ``SitlExchange.step`` answers SITL's servo packets until the JSON timestamp reaches
t_k, then waits for SITL's next packet and holds it unanswered. SITL blocks waiting for each
answer, so the firmware is frozen between ticks: everything it wrote to its MAVLink port during
the step is there when the service phase reads it, and what the vehicle service sends in its
phase is read by the firmware in the next sim step.

Time: the firmware's clock starts at SITL's first packet (``boot_ns``, the caller's time then)
and runs with the caller's: JSON time = now - boot. Before SITL sends anything (it waits for a
client on serial0 before it boots) the vehicle rests at its start and time goes on.

``SitlProcess`` starts SITL (``MODEL=JSON INSTANCE=N SPEEDUP=K launcher``) with its output on
ours (the component log), stops it by its PID, and it dies with us (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from shared.sitl import json_port, mavlink_port
from sim.vehicle.json_backend import (
    JsonPhysics,
    PacketError,
    ServoPacket,
    decode_servos,
    encode_state,
)
from sim.vehicle.json_link import sitl_arguments

log = logging.getLogger("seapick.sim.vehicle")
SLACK_S = 1e-6  # a step within 1 us of the target reaches it (float seconds)
POLL_S = 0.2  # wall: how often a wait for SITL checks that it is still alive
WARN_EVERY_S = 10.0  # wall: "still waiting for SITL" at most this often
UNLOCKED_WAIT_S = 0.05  # wall: before lockstep, a step waits this long for SITL's next packet
MAX_STEPS = 100_000  # per call: one tick of sim time is at most a few hundred packets


class SitlGone(RuntimeError):
    """SITL exited (or its socket closed) while a step waited for it."""


class SitlExchange:
    """The JSON exchange over a blocking UDP socket on 127.0.0.1:``port``, driven by steps.

    ``alive()`` returns None while SITL runs (its exit status once it is gone);
    ``expect_first()`` says SITL is sure to send its first packet soon (a GCS is on serial0),
    so a step waits for it instead of letting time go on without the firmware.
    """

    def __init__(
        self,
        physics: JsonPhysics,
        port: int,
        host: str = "127.0.0.1",
        alive: Callable[[], int | None] = lambda: None,
        expect_first: Callable[[], bool] = lambda: False,
    ) -> None:
        self.physics = physics
        self.alive, self.expect_first = alive, expect_first
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"ardusub-sitl: cannot bind udp {host}:{port}: {exc}") from None
        self.port = port
        self.boot_ns: int | None = None
        self.locked = False  # a GCS is on serial0: SITL sends a packet per answer, always
        self.pending: tuple[ServoPacket, Any] | None = None
        self.frame_rate = 0
        self.counters = {"packets": 0, "resent": 0, "duplicates": 0, "bad": 0}
        self._last: tuple[int, bytes] | None = None  # the last frame answered, its answer
        self._logged_bad = -math.inf

    def close(self) -> None:
        self.sock.close()

    @property
    def booted(self) -> bool:
        return self.boot_ns is not None

    # -- receiving ---------------------------------------------------------------------------
    def _take(self, data: bytes, addr: Any) -> bool:
        """One datagram; True when it is a new servo packet, now held."""
        try:
            packet = decode_servos(data)
        except PacketError as exc:
            self.counters["bad"] += 1
            now = time.monotonic()
            if now - self._logged_bad >= WARN_EVERY_S:
                self._logged_bad = now
                log.warning("ardusub-sitl: dropped a datagram: %s (from %s)", exc, addr)
            return False
        if self.pending is not None and packet.frame_count == self.pending[0].frame_count:
            self.counters["duplicates"] += 1  # SITL re-sent the frame we hold (a long pause)
            return False
        if self._last is not None and packet.frame_count == self._last[0]:
            self.counters["resent"] += 1  # our answer was lost: the same answer again
            self.sock.sendto(self._last[1], addr)
            return False
        self.pending = (packet, addr)
        return True

    def poll(self, drain: bool = False) -> bool:
        """Read what is there without waiting (until a packet is held, or with ``drain`` all
        of it); True when a packet is held."""
        self.sock.setblocking(False)
        try:
            while drain or self.pending is None:
                try:
                    data, addr = self.sock.recvfrom(4096)
                except (BlockingIOError, InterruptedError):
                    break
                self._take(data, addr)
        finally:
            self.sock.setblocking(True)
        return self.pending is not None

    def wait(self, limit_s: float | None = None) -> bool:
        """Until SITL's next packet is held (True), or ``limit_s`` of wall time passed (False;
        None: no limit). SitlGone if SITL exits meanwhile."""
        self.sock.settimeout(POLL_S if limit_s is None else min(POLL_S, limit_s))
        began = warned = time.monotonic()
        while self.pending is None:
            try:
                data, addr = self.sock.recvfrom(4096)
            except TimeoutError:
                status = self.alive()
                if status is not None:
                    raise SitlGone(f"ArduSub SITL exited with status {status}") from None
                now = time.monotonic()
                if limit_s is not None and now - began >= limit_s:
                    return False
                if now - warned >= WARN_EVERY_S:
                    warned = now
                    log.warning("ardusub-sitl: no servo packet for %.0f s (wall)", now - began)
                continue
            except OSError as exc:
                raise SitlGone(f"ArduSub SITL's JSON socket: {exc}") from None
            self._take(data, addr)
        return True

    # -- stepping ----------------------------------------------------------------------------
    def _answer(self) -> None:
        assert self.pending is not None
        self.poll(drain=True)  # copies of the held frame SITL re-sent while we held it
        packet, addr = self.pending
        self.pending = None
        self.frame_rate = packet.frame_rate
        reply = encode_state(self.physics.step(packet.pwm, 1.0 / packet.frame_rate))
        self._last = (packet.frame_count, reply)
        self.counters["packets"] += 1
        self.sock.sendto(reply, addr)

    def advance_to(self, t_s: float, limit_s: float | None = None) -> int:
        """Answer packets until the JSON time reaches ``t_s``, then hold the next; the count.
        ``limit_s``: stop when SITL sends nothing that long (it is not in lockstep yet)."""
        n = 0
        while self.pending is not None and self.physics.t < t_s - SLACK_S and n < MAX_STEPS:
            self._answer()
            n += 1
            if not self.wait(limit_s):
                break
        return n

    def step(self, now_ns: int) -> int:
        """The lockstep step at the caller's time ``now_ns``; returns the packets answered.

        Until a GCS is on serial0 SITL may stop sending at any time (it waits for that client
        before it boots the vehicle): then a step answers what comes and goes on without it.
        From then on (``locked``) every step runs the firmware exactly to ``now_ns``."""
        if self.boot_ns is None:
            if not self.poll():
                if not self.expect_first():
                    return 0  # SITL sends nothing yet: time goes on without it
                self.wait()
            self.boot_ns = now_ns
            log.info("ardusub-sitl: the firmware's first physics step")
        if not self.locked and self.expect_first():
            self.locked = True
            log.info("ardusub-sitl: a GCS is on serial0: the firmware runs in lockstep")
        if self.pending is None and not self.poll():
            if not self.locked:
                return 0
            self.wait()
        limit = None if self.locked else UNLOCKED_WAIT_S
        return self.advance_to((now_ns - self.boot_ns) / 1e9, limit)


def gcs_connected(port: int) -> bool:
    """A TCP connection to 127.0.0.1:``port`` is established (Linux /proc/net/tcp)."""
    local = f"0100007F:{port:04X}"
    with contextlib.suppress(OSError):
        for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
            fields = line.split()
            if len(fields) > 3 and fields[1] == local and fields[3] == "01":
                return True
    return False


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    with contextlib.suppress(Exception):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def parm_lines(config: Mapping[str, Any]) -> str:
    """The defaults file of the firmware's parameters from a checked ``sim.vehicle`` config:
    the physics rate and the ``ardusub`` overrides (after sub.parm and ardusub_json.parm)."""
    lines = [f"SIM_RATE_HZ {int(config['sitl_rate_hz'])}"]
    lines += [f"{k} {float(v):g}" for k, v in dict(config["ardusub"]).items()]
    return "\n".join(lines) + "\n"


class SitlProcess:
    """ArduSub SITL on the JSON backend, a child of this process, stopped by its PID."""

    def __init__(self, launcher: Path, config: Mapping[str, Any], workdir: Path) -> None:
        self.launcher, self.workdir = launcher, workdir
        self.instance = int(config["sitl_instance"])
        self.mavlink_port = mavlink_port(self.instance)
        self.json_port = json_port(self.instance)
        workdir.mkdir(parents=True, exist_ok=True)
        parm = workdir / "seapick.parm"
        parm.write_text(parm_lines(config))
        defaults, files, *device = sitl_arguments(launcher, external_nav=bool(config["dvl"]))
        self.args = [str(launcher), defaults, f"{files},{parm}", *device]
        home = (
            config["origin_lat_deg"],
            config["origin_lon_deg"],
            0.0,
            config["start_heading_deg"],
        )
        self.env = dict(
            os.environ,
            MODEL="JSON",
            INSTANCE=str(self.instance),
            SPEEDUP=str(int(config["sitl_speedup"])),
            TMPDIR=str(workdir),
            SITL_HOME=",".join(f"{x:.7f}".rstrip("0").rstrip(".") for x in home),
        )
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(  # output: ours, i.e. the component log
            self.args, env=self.env, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent
        )
        log.info(
            "ArduSub SITL instance %d started (pid %d): MAVLink tcp 127.0.0.1:%d, JSON udp %d",
            self.instance,
            self.proc.pid,
            self.mavlink_port,
            self.json_port,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid if self.proc is not None else 0

    def status(self) -> int | None:
        """None while it runs, its exit status once it is gone."""
        return None if self.proc is None else self.proc.poll()

    def gcs_connected(self) -> bool:
        return gcs_connected(self.mavlink_port)

    def stop(self) -> None:
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(1.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGKILL)
            proc.wait(5.0)
        log.info("ArduSub SITL instance %d stopped (%s)", self.instance, proc.returncode)
