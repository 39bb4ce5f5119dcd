"""A small simulated stack with every service that answers a command, for the command fuzzer.

Real processes under the launcher (shared/runtime/launcher.py) on a private Zenoh router,
sim time at ``SPEED``: the sim clock, sim.vehicle + vehicle, sim.pneumatic + sim.arm +
manipulator, sim.world, a sim camera + camera, the sequencer (autostart off), the logger (dive
by command) and teleop (no input device, no page). ``FuzzStack`` watches every service's health
and the launcher's pids and restarts, puts the vehicle and arm back to safe after a fuzz run
(``make_safe``) and checks that everything is as before (``check_healthy``).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from shared.bus import Bus, CommandFailed, ZenohSettings
from shared.messages import (
    ArmStop,
    ArmVent,
    DiveRequest,
    Empty,
    LeaseRequest,
    ReleaseRequest,
    SetModeRequest,
)
from shared.messages.sim import PneumaticInject, SimVehicleInject
from shared.messages.vehicle import ArmRequest
from shared.runtime.launcher import Launcher
from shared.runtime.launchfile import free_port, load
from shared.topics import HEALTH, TOPICS, Topic, topic

VEHICLE = "rovfz"
STATION = "fuzz"
CAMERA = "top"
SPEED = 5.0  # sim time: the fuzz needs little of it; slower copes with a loaded machine
KEY_PARAMS = {"camera": CAMERA, "station": STATION}  # fills {param} of the command keys

LAUNCH = """
[launch]
vehicle = "{vehicle}"
simulation = true
speed = {speed}

[zenoh]
listen = ["{endpoint}"]

[sim]
world_seed = 3
patch_size_m = 4.0
sea_cucumbers = 1
urchins = 1
scallops = 1
near_start = 3

[sim.clock]
rate_hz = 25.0

[sim.vehicle]
mavlink = "udpout:127.0.0.1:{mav_port}"
truth_rate_hz = 5.0
physics_rate_hz = 25.0
ardusub = {{ FS_GCS_TIMEOUT = 20.0 }}

[sim.pneumatic]
port = "{pty}"
rate_hz = 50.0
readback_hz = 50
truth_hz = 5.0
watchdog_s = 5.0

[sim.arm]
rate_hz = 5.0

[sim.world]

[sim.camera_top]
component = "camera"
name = "{camera}"
width = 96
height = 72
fps = 1.0
noise = false
marine_snow = false

[services.logger]
directory = "{logs}"
trigger = "command"

[services.vehicle]
mavlink = "udpin:127.0.0.1:{mav_port}"
telemetry_rate_hz = 5.0
fast_stream_hz = 5.0
link_timeout_s = 6.0
local_position_timeout_s = 3.0
publish_mavlink = false

[services.manipulator]
port = "{pty}"
control_hz = 50.0
state_hz = 20.0
viz_hz = 0.5
readback_timeout_s = 5.0
depth_max_age_s = 5.0

[services.camera_top]
component = "camera"
name = "{camera}"
source = "sim"

[services.perception]
camera = "{camera}"

[services.sequencer]
mission = "missions/collect.py"
autostart = false

[services.teleop]
station = "{station}"
input = "none"
page = false
auto_acquire = false
"""


def command_topics() -> list[Topic]:
    """Every command key of the topic table: a new command is fuzzed without a change here."""
    return [t for t in TOPICS if t.kind == "command"]


class FuzzStack:
    def __init__(self, workdir: Path) -> None:
        self.workdir = Path(workdir)
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        text = LAUNCH.format(
            vehicle=VEHICLE,
            speed=SPEED,
            endpoint=self.endpoint,
            mav_port=free_port(),
            pty=self.workdir / "pneumatic",
            camera=CAMERA,
            logs=self.workdir / "logs",
            station=STATION,
        )
        path = self.workdir / "fuzz.toml"
        path.write_text(text)
        self.spec = load(path)
        self.launcher = Launcher(self.spec, log_dir=str(self.workdir / "proc"))
        self.health: dict[str, Any] = {}
        self.truth: Any = None
        self.telemetry: Any = None
        self.arm_state: Any = None
        self._stop = threading.Event()
        self.bus: Bus | None = None

    @property
    def services(self) -> list[str]:
        return [c.entry.instance for c in self.launcher.children]

    # -- life cycle -----------------------------------------------------------------------
    def start(self, timeout_s: float = 60.0) -> None:
        self.launcher.open_network()
        self.launcher.start()
        threading.Thread(target=self._poll, daemon=True).start()
        self.bus = Bus.open(VEHICLE, "fuzzer", ZenohSettings(connect=(self.endpoint,)))
        self.bus.subscribe(HEALTH, self._on_health, with_key=True)
        self.bus.subscribe(topic("sim/vehicle/truth"), lambda m: setattr(self, "truth", m))
        self.bus.subscribe(topic("vehicle/telemetry"), lambda m: setattr(self, "telemetry", m))
        self.bus.subscribe(topic("manipulator/state"), lambda m: setattr(self, "arm_state", m))
        self.wait_ready(timeout_s)

    def _poll(self) -> None:
        while not self._stop.is_set():
            self.launcher.poll()
            time.sleep(0.1)

    def stop(self) -> None:
        self._stop.set()
        if self.bus is not None:
            self.bus.close()
        self.launcher.stop()

    def _on_health(self, msg: Any, key: str) -> None:
        self.health[msg.service] = msg

    # -- readiness and checks -------------------------------------------------------------
    def problems(self) -> list[str]:
        """What is not (yet) healthy: a service silent, starting or in error, the autopilot or
        the arm not linked. ``degraded`` passes: on a loaded two-core machine a sim part may
        say it fell behind the clock; the links checked here are what must be up."""
        out = []
        for name in self.services:
            h = self.health.get(name)
            if h is None or h.state not in ("ok", "degraded"):
                state = h.state if h else "no health"
                out.append(f"{name}: {state} {h.last_error if h else ''}".strip())
        tm, arm = self.telemetry, self.arm_state
        if tm is None or tm.link != "connected":
            out.append(f"vehicle link: {tm.link if tm else 'no telemetry'}")
        if arm is None or arm.link != "connected":
            out.append(f"manipulator link: {arm.link if arm else 'no state'}")
        return out

    def wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if not self.problems():
                return
            time.sleep(0.2)
        raise AssertionError(f"stack not healthy after {timeout_s:g} s: {self.problems()}")

    def pids(self) -> dict[str, int | None]:
        return {c.entry.instance: c.pid for c in self.launcher.children}

    def restarts(self) -> dict[str, int]:
        return {c.entry.instance: c.restarts for c in self.launcher.children}

    def exits(self) -> list[str]:
        """Every service that exited since the start (restarted or waiting to be): its
        restarts, exit status and the last error its log shows; [] when none did."""
        out = []
        for c in self.launcher.children:
            if c.last_exit is None and not c.restarts:
                continue
            out.append(f"{c.entry.instance}: {c.restarts} restart(s), exit status {c.last_exit}, "
                       f"{c.state}; {_last_error(c.log_path)}")  # fmt: skip
        return out

    def bus_errors(self) -> dict[str, int]:
        """Each service's ``bus.errors``: handler exceptions answered as internal errors."""
        return {s: h.counters.get("bus.errors", 0) for s, h in self.health.items()}

    # -- after a fuzz run -----------------------------------------------------------------
    def request(self, key: str, msg: Any, timeout: float = 5.0) -> Any:
        assert self.bus is not None
        t = topic(key)
        params = {p: KEY_PARAMS[p] for p in t.params}
        return self.bus.request(t, msg, timeout=timeout, **params)

    def try_request(self, key: str, msg: Any, timeout: float = 5.0) -> str:
        try:
            return f"ok: {self.request(key, msg, timeout)}"
        except CommandFailed as exc:
            return f"{type(exc).__name__}: {exc.reason}"

    def make_safe(self) -> list[str]:
        """Undo what random valid commands may have done: faults cleared, the driver plugged
        in, motion released, the arm vented, the vehicle disarmed in MANUAL, no dive open."""
        said = [
            self.try_request(
                "sim/vehicle/cmd/inject",
                SimVehicleInject(
                    leak=False,
                    depth_sensor_fault=False,
                    mute_gcs_s=0.01,
                    current_ned_m_s=(0.0, 0.0, 0.0),
                    teleport_ned_m=(0.0, 0.0, 2.0),
                    teleport_yaw_rad=0.0,
                ),
            ),
            self.try_request("sim/pneumatic/inject", PneumaticInject(action="replug")),
        ]
        # a fresh boot ends any long injected outage (and boots disarmed)
        said.append(self.try_request("sim/vehicle/cmd/inject", SimVehicleInject(reboot_s=0.1)))
        time.sleep(1.0)
        said += [
            self.try_request("manipulator/cmd/stop", ArmStop(reason="fuzz done")),
            self.try_request("manipulator/cmd/vent", ArmVent(reason="fuzz done")),
            self.try_request("logger/dive", DiveRequest(action="stop")),
        ]
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:  # the autopilot may be booting: retry till it obeys
            ok = [
                self.try_request("vehicle/cmd/release", ReleaseRequest()),
                self.try_request("vehicle/cmd/disarm", ArmRequest()),
                self.try_request("vehicle/cmd/set_mode", SetModeRequest(mode="MANUAL")),
            ]
            tm, truth = self.telemetry, self.truth
            up = truth is not None and truth.autopilot_up and not truth.armed
            if all(s.startswith("ok") for s in ok) and up and tm is not None and not tm.armed:
                return said + ok
            time.sleep(0.5)
        raise AssertionError(f"could not make the vehicle safe: {said + ok}")

    def check_valid_commands(self) -> dict[str, str]:
        """A valid command on each service still gets its proper answer."""
        replies = {
            "vehicle/cmd/disarm": self.request("vehicle/cmd/disarm", ArmRequest()),
            "manipulator/cmd/vent": self.request("manipulator/cmd/vent", ArmVent()),
            "camera/{camera}/info": self.request("camera/{camera}/info", Empty()),
            "logger/dive": self.request("logger/dive", DiveRequest(action="start", note="fuzz")),
            "teleop/{station}/lease": self.request(
                "teleop/{station}/lease", LeaseRequest(action="take", requester=STATION)
            ),
        }
        self.request("logger/dive", DiveRequest(action="stop"))
        return {k: type(v).__name__ for k, v in replies.items()}


def _last_error(log_path: str) -> str:
    """The last traceback's last line (or ERROR line) of a component's log, for a report."""
    try:
        lines = Path(log_path).read_text(errors="replace").splitlines()
    except OSError:
        return "no log"
    for i in range(len(lines) - 1, -1, -1):
        if lines[i].startswith("Traceback"):
            tail = next((x for x in lines[i + 1 :] if x and not x.startswith(" ")), "")
            return f"{lines[i - 1] if i else ''} {tail}".strip()
    errors = [x for x in lines if " ERROR " in x]
    return errors[-1] if errors else "no error in its log"
