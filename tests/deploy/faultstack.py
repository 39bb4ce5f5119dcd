"""The simulated dive for the fault tests and the soak: every service of deploy/sim.toml (vehicle,
manipulator, camera_top, perception, sequencer, logger) and the sim parts they need, as real
processes under the launcher on a private Zenoh router and MAVLink port, paced sim time at
``speed``, on a small world with its animals near the dive start.

``FaultStack`` watches every service's health, the sequencer's events and summary, the vehicle's
telemetry and the arm's state (each sample with its wall receive time), and gives the
launcher's pids and restart counts; ``kill9`` kills a service and measures how long until its
replacement is alive again. ``read_log`` reads the logger's MCAP parts back.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shared.bus import Bus, CommandFailed, ZenohSettings
from shared.runtime.launcher import Launcher
from shared.runtime.launchfile import free_port, load
from shared.topics import HEALTH, topic

REPO = Path(__file__).resolve().parents[2]
VEHICLE = "rovft"
SERVICES = ("vehicle", "manipulator", "camera_top", "perception", "sequencer", "logger")
# The paced clock lets no service fall more than this much sim time behind (deploy/sim.toml:
# 0.15 s of wall at 10x), whatever the speed: under the services' sim-time timeouts (a goto's
# 2 s without local position) so a starved process does not turn into a lost sensor.
MAX_LAG_SIM_S = 1.5

LAUNCH = """
[launch]
vehicle = "{vehicle}"
simulation = true
speed = {speed}

[zenoh]
listen = ["{endpoint}"]

[sim]
world_seed = 4
patch_size_m = 4.0
depth_m = 6.0
current_mps = 0.1
sea_cucumbers = 2
urchins = 2
scallops = 2
near_start = 6
start_radius_m = 1.0
stones_per_m2 = 0.5

[sim.clock]
rate_hz = 25.0
pace = true
max_lag_wall_s = {max_lag_wall_s}

[sim.vehicle]
mavlink = "udpout:127.0.0.1:{mav_port}"
truth_rate_hz = 10.0
physics_rate_hz = 25.0
# ArduSub's GCS failsafe counts sim time: 30 s is 5 s of wall at 6x, longer than the vehicle
# service's restart on a loaded two-core machine (2-5 s); past it the vehicle holds its depth
# (3) rather than disarming (ArduSub's 2), as a vehicle should when its companion dies
ardusub = {{ FS_GCS_TIMEOUT = 30.0, FS_GCS_ENABLE = 3 }}

[sim.pneumatic]
port = "{pty}"
rate_hz = 50.0
readback_hz = 50
truth_hz = 10.0
watchdog_s = 5.0

[sim.arm]
rate_hz = 10.0

[sim.world]

[sim.camera_top]
component = "camera"
name = "top"
width = 320
height = 240
fps = 2.0
jpeg_quality = 80

[services.logger]
directory = "{logs}"
trigger = "always"
exclude_keys = ["seapick/*/sim/camera/**", "seapick/*/sim/pneumatic/truth",
                "seapick/*/sim/arm/truth", "seapick/*/manipulator/scene",
                "seapick/*/sim/clock/ack"]

[services.vehicle]
mavlink = "udpin:127.0.0.1:{mav_port}"
telemetry_rate_hz = 10.0
fast_stream_hz = 10.0
link_timeout_s = 6.0
local_position_timeout_s = 3.0
publish_mavlink = false

[services.manipulator]
port = "{pty}"
control_hz = 50.0
state_hz = 8.0
viz_hz = 1.0
readback_timeout_s = 5.0
depth_max_age_s = 5.0

[services.camera_top]
component = "camera"
name = "top"
source = "sim"

[services.perception]
camera = "top"

[services.sequencer]
mission = "{mission}"
{sequencer_extra}
"""


@dataclass
class Stamped:
    wall: float  # time.monotonic() when it arrived
    msg: Any


class FaultStack:
    def __init__(
        self, workdir: Path, mission: Path, speed: float = 5.0, sequencer_extra: str = ""
    ) -> None:
        self.workdir = Path(workdir)
        self.speed = speed
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.logs = self.workdir / "logs"
        text = LAUNCH.format(
            vehicle=VEHICLE,
            speed=speed,
            endpoint=self.endpoint,
            mav_port=free_port(),
            pty=self.workdir / "pneumatic",
            logs=self.logs,
            mission=mission,
            sequencer_extra=sequencer_extra,
            max_lag_wall_s=round(max(min(MAX_LAG_SIM_S / speed, 0.25), 0.02), 3),
        )
        path = self.workdir / "faults.toml"
        path.write_text(text)
        self.spec = load(path)
        self.launcher = Launcher(self.spec, log_dir=str(self.workdir / "proc"))
        self.health: dict[str, Any] = {}
        self.health_seen: dict[str, float] = {}  # service -> monotonic time of its last health
        self.events: list[Any] = []
        self.summaries: list[Any] = []
        self.telemetry: deque[Stamped] = deque(maxlen=20000)
        self.arm: deque[Stamped] = deque(maxlen=20000)
        self.truth: deque[Stamped] = deque(maxlen=20000)  # sim/vehicle/truth
        self.pneumatic: deque[Stamped] = deque(maxlen=20000)  # sim/pneumatic/truth
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.bus: Bus | None = None

    # -- life cycle -----------------------------------------------------------------------
    def start(self) -> None:
        self.launcher.open_network()
        self.bus = Bus.open(VEHICLE, "faults", ZenohSettings(connect=(self.endpoint,)))
        self.bus.subscribe(HEALTH, self._on_health)
        self.bus.subscribe(topic("sequencer/event"), self.events.append)
        self.bus.subscribe(topic("sequencer/summary"), self._on_summary)
        self.bus.subscribe(topic("vehicle/telemetry"), self._stamped(self.telemetry))
        self.bus.subscribe(topic("manipulator/state"), self._stamped(self.arm))
        self.bus.subscribe(topic("sim/vehicle/truth"), self._stamped(self.truth))
        self.bus.subscribe(topic("sim/pneumatic/truth"), self._stamped(self.pneumatic))
        self.launcher.start()
        threading.Thread(target=self._poll, daemon=True).start()

    def _poll(self) -> None:
        while not self._stop.is_set():
            self.launcher.poll()
            time.sleep(0.05)

    def stop(self) -> None:
        self._stop.set()
        if self.bus is not None:
            self.bus.close()
            self.bus = None
        self.launcher.stop()

    def _on_health(self, msg: Any) -> None:
        with self._lock:
            self.health[msg.service] = msg
            self.health_seen[msg.service] = time.monotonic()

    def _on_summary(self, msg: Any) -> None:
        if not self.summaries or self.summaries[-1].stamp_ns != msg.stamp_ns:
            self.summaries.append(msg)

    @staticmethod
    def _stamped(into: deque):
        return lambda m: into.append(Stamped(time.monotonic(), m))

    # -- what the launcher says ---------------------------------------------------------------
    def child(self, instance: str):
        return next(c for c in self.launcher.children if c.entry.instance == instance)

    def pids(self) -> dict[str, int | None]:
        return {c.entry.instance: c.pid for c in self.launcher.children}

    def restarts(self) -> dict[str, int]:
        return {c.entry.instance: c.restarts for c in self.launcher.children}

    def status(self) -> dict:
        """``seapick status --json`` on this stack's network (the operator's view)."""
        out = subprocess.run(
            [sys.executable, "-m", "shared.cli", "status", "--json", "--window", "0.5"]
            + ["--connect", self.endpoint, "--vehicle", VEHICLE],
            capture_output=True,
            text=True,
            timeout=30,
            cwd=REPO,
            env=dict(os.environ, PYTHONPATH=str(REPO)),
        )
        if out.returncode != 0:
            raise AssertionError(f"seapick status failed: {out.stderr}")
        return json.loads(out.stdout)

    # -- faults ---------------------------------------------------------------------------
    def kill9(self, instance: str, timeout_s: float = 30.0) -> dict[str, float]:
        """kill -9 a service; returns seconds (wall) until the launcher started its
        replacement (``respawn_s``) and until that replacement published health
        (``alive_s``: the process is up, on the bus, running its component)."""
        old = self.pids()[instance]
        assert old, f"{instance} is not running"
        killed = time.monotonic()
        os.kill(old, signal.SIGKILL)
        respawn = alive = None
        deadline = killed + timeout_s
        while time.monotonic() < deadline and alive is None:
            new = self.pids()[instance]
            if respawn is None and new and new != old:
                respawn = time.monotonic() - killed
            h = self.health.get(instance)
            if respawn is not None and h is not None and h.pid == new:
                alive = self.health_seen[instance] - killed
            time.sleep(0.02)
        if alive is None:
            raise AssertionError(f"{instance} not back within {timeout_s:g} s of kill -9")
        return {"respawn_s": round(respawn or 0.0, 3), "alive_s": round(alive, 3)}

    def request(self, key: str, msg: Any, timeout: float = 5.0, **params: str) -> Any:
        assert self.bus is not None
        return self.bus.request(topic(key), msg, timeout=timeout, **params)

    def try_request(self, key: str, msg: Any, timeout: float = 5.0, **params: str) -> str:
        try:
            return f"ok: {self.request(key, msg, timeout, **params)}"
        except CommandFailed as exc:
            return f"{type(exc).__name__}: {exc.reason}"

    # -- waiting --------------------------------------------------------------------------
    def wait(self, predicate, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.05)
        tail = "; ".join(f"{e.kind}: {e.detail}" for e in self.events[-8:])
        raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what} ({tail})")

    def state(self) -> str:
        states = [e for e in self.events if e.kind == "state"]
        return states[-1].detail if states else ""

    def kinds(self, kind: str) -> list[Any]:
        return [e for e in self.events if e.kind == kind]

    def latest_telemetry(self) -> Any:
        return self.telemetry[-1].msg if self.telemetry else None

    def latest_arm(self) -> Any:
        return self.arm[-1].msg if self.arm else None

    @staticmethod
    def between(samples: deque, t0: float, t1: float) -> list[Any]:
        """The messages of ``samples`` that arrived between wall times t0 and t1."""
        return [s.msg for s in list(samples) if t0 <= s.wall <= t1]


def read_log(directory: Path, scratch: Path) -> dict[str, Any]:
    """The one dive under ``directory``: its parts and, per topic, the (log_time_ns,
    publish_time_ns) of every message across the parts, in order. A part a kill -9 left
    without its summary is first made whole by ``seapick log recover`` (into ``scratch``),
    as an operator would; ``recovered`` names those parts."""
    from mcap.reader import make_reader

    from services.logger.recover import recover

    dives = [p for p in Path(directory).iterdir() if p.is_dir()]
    assert len(dives) == 1, f"expected one dive folder in {directory}, got {dives}"
    parts = sorted(dives[0].glob("*.mcap"))
    times: dict[str, list[tuple[int, int]]] = {}
    recovered, messages = [], {}
    for part in parts:
        with part.open("rb") as f:
            try:
                make_reader(f).get_summary()
                source = part
            except Exception:  # no footer/summary: cut by the kill
                source = Path(scratch) / (part.stem + ".recovered.mcap")
                recover(part, source)
                recovered.append(part.name)
        with source.open("rb") as f:
            n = 0
            for _schema, channel, message in make_reader(f).iter_messages():
                times.setdefault(channel.topic, []).append((message.log_time, message.publish_time))
                n += 1
        messages[part.name] = n
    for v in times.values():
        v.sort()
    return {
        "dive": dives[0],
        "parts": parts,
        "recovered": recovered,
        "messages": messages,  # per part
        "times": times,
    }


def largest_gap_s(stamps_ns: list[int], after_ns: int = 0, before_ns: int | None = None) -> float:
    """The longest silence (s) between consecutive stamps inside [after_ns, before_ns]."""
    sel = [t for t in stamps_ns if t >= after_ns and (before_ns is None or t <= before_ns)]
    return max((b - a for a, b in zip(sel, sel[1:], strict=False)), default=0) / 1e9
