"""A simulated stack for the acceptance tests: ``seapick launch`` on a temp launch file with
sim.clock, sim.vehicle and the vehicle service, and an observer bus joined to its router."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from shared.bus import Bus, ZenohSettings
from shared.messages import Health
from shared.messages.vehicle import StatusText, VehicleTelemetry
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH, LOG, topic
from tests.foundation.stack import wait_for

REPO = Path(__file__).resolve().parents[2]
TELEMETRY = topic("vehicle/telemetry")
TRUTH = topic("sim/vehicle/truth")
STATUSTEXT = topic("vehicle/statustext")
TF = topic("vehicle/tf")
MAVLINK = topic("vehicle/mavlink")


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


class SimStack:
    def __init__(
        self,
        tmp: Path,
        speed: float = 6.0,
        sim: dict | None = None,
        service: dict | None = None,
        twin: bool = True,
        clock: dict | None = None,
    ):
        """``twin``: sim.clock and sim.vehicle on the sim clock; False: the vehicle service
        alone on the wall clock, on the autopilot ``service["mavlink"]`` names (ArduSub SITL).
        ``clock``: [sim.clock] keys (e.g. ``lockstep``)."""
        self.zenoh = f"tcp/127.0.0.1:{free_port()}"
        port = free_port()
        # as deploy/sim.toml and ArduSub SITL: the autopilot sends to the port the service listens on
        sim = {"mavlink": f"udpout:127.0.0.1:{port}", **(sim or {})}
        service = {"mavlink": f"udpin:127.0.0.1:{port}", **(service or {})}
        lines = [
            "[launch]",
            'vehicle = "rov1"',
            f"simulation = {_toml(twin)}",
            f"speed = {speed}",
            "",
            "[zenoh]",
            f'listen = ["{self.zenoh}"]',
            "",
        ]
        if twin:
            lines += ["[sim.clock]"] + [f"{k} = {_toml(v)}" for k, v in (clock or {}).items()]
            lines += ["", "[sim.vehicle]"]
            lines += [f"{k} = {_toml(v)}" for k, v in sim.items()]
        lines += ["", "[services.vehicle]"] + [f"{k} = {_toml(v)}" for k, v in service.items()]
        self.path = tmp / "stack.toml"
        self.path.write_text("\n".join(lines) + "\n")
        self.log_dir = tmp / "logs"
        env = dict(os.environ, PYTHONPATH=str(REPO))
        env.pop("SEAPICK_ZENOH_CONNECT", None)
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "shared.cli",
                "launch",
                str(self.path),
                "--no-table",
                "--log-dir",
                str(self.log_dir),
            ],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        self.bus = Bus.open("rov1", "acceptance", ZenohSettings(connect=(self.zenoh,)))
        self.tm: list[VehicleTelemetry] = []
        self.truth: list[Any] = []
        self.texts: list[StatusText] = []
        self.health: dict[str, Health] = {}
        self.tf: list[Any] = []
        self.logs: list[Any] = []
        self.packets: Counter[tuple[str, str]] = Counter()  # (direction, name)
        self.bus.subscribe(TF, self.tf.append)
        self.bus.subscribe(LOG, self.logs.append, service="vehicle")
        self.bus.subscribe(MAVLINK, lambda p: self.packets.update([(p.direction, p.name)]))
        self.bus.subscribe(TELEMETRY, self.tm.append)
        self.bus.subscribe(TRUTH, self.truth.append)
        self.bus.subscribe(STATUSTEXT, self.texts.append)
        self.bus.subscribe(HEALTH, lambda h: self.health.__setitem__(h.service, h))

    # -- observing -----------------------------------------------------------------------
    def last(self) -> VehicleTelemetry:
        return self.tm[-1]

    def until(self, predicate, timeout: float, what: str) -> VehicleTelemetry:
        """Wait (wall s) until the newest telemetry satisfies ``predicate``; returns it."""
        return wait_for(
            lambda: bool(self.tm) and predicate(self.tm[-1]) and self.tm[-1], timeout, what=what
        )

    def since(self, stamp_ns: int) -> list[VehicleTelemetry]:
        return [t for t in list(self.tm) if t.stamp_ns >= stamp_ns]

    def sim_sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of sim time (by the telemetry's stamps)."""
        start = self.until(lambda t: True, 10, "telemetry").stamp_ns
        wait_for(
            lambda: self.tm[-1].stamp_ns - start >= seconds * 1e9,
            seconds + 30,
            what=f"{seconds} s of sim time",
        )

    def pid(self, instance: str) -> int:
        key = f"pid.{instance}"
        return wait_for(
            lambda: (h := self.health.get("launcher")) and h.counters.get(key),
            10,
            what=f"the pid of {instance}",
        )

    def request(self, name: str, req: Any, timeout: float = 30.0) -> Any:
        return self.bus.request(topic(f"vehicle/cmd/{name}"), req, timeout=timeout)

    def log(self, instance: str = "vehicle") -> str:
        path = self.log_dir / f"{instance}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def close(self) -> str:
        self.bus.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.stdout.read().decode(errors="replace") if self.proc.stdout else ""


def start(tmp: Path, **kw: Any) -> SimStack:
    stack = SimStack(tmp, **kw)
    try:
        stack.until(
            lambda t: t.link == "connected" and t.depth_m is not None and t.attitude_valid,
            60,
            "the vehicle service connected to sim.vehicle",
        )
    except BaseException:
        print(stack.close(), stack.log(), stack.log("sim.vehicle"))
        raise
    return stack


def arm_when_ready(stack: SimStack, timeout: float = 30.0) -> None:
    """Arm as soon as the autopilot allows (it refuses while its AHRS initialises)."""
    from shared.bus import CommandRejected
    from shared.messages.vehicle import ArmRequest

    deadline = time.monotonic() + timeout
    while True:
        try:
            stack.request("arm", ArmRequest())
            return
        except CommandRejected:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
