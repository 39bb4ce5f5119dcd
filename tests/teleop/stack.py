"""A simulated stack with a surface station: ``seapick launch`` on a temp launch file with the
simulated vehicle, pneumatic driver and arm, the vehicle and manipulator services, and a teleop
station whose gamepad is simulated inside SDL (tests.teleop.vpad_teleop). An observer bus
decodes every MANUAL_CONTROL the vehicle service sends (from ``vehicle/mavlink``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from shared.bus import Bus, ZenohSettings
from shared.messages import Health
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH, topic
from tests.foundation.stack import wait_for
from tests.teleop.vpad_teleop import VPAD, VPadCommand

REPO = Path(__file__).resolve().parents[2]


class TeleopStack:
    def __init__(self, tmp: Path, arm: bool = True) -> None:
        self.zenoh = f"tcp/127.0.0.1:{free_port()}"
        mav = free_port()
        self.http_port = free_port()
        pty = tmp / "pneumatic"
        lines = [
            "[launch]",
            'vehicle = "rov1"',
            "simulation = true",
            "speed = 1.0",
            "restart = false",
            "[zenoh]",
            f'listen = ["{self.zenoh}"]',
            "[sim.clock]",
            "[sim.vehicle]",
            f'mavlink = "udpout:127.0.0.1:{mav}"',
            "ahrs_init_s = 0.0",
        ]
        if arm:
            lines += ["[sim.pneumatic]", f'port = "{pty}"', "[sim.arm]"]
        lines += [
            "[services.vehicle]",
            f'mavlink = "udpin:127.0.0.1:{mav}"',
            "link_timeout_s = 5.0",
        ]
        if arm:
            lines += ["[services.manipulator]", f'port = "{pty}"']
        lines += [
            "[services.teleop_a]",
            'module = "tests.teleop.vpad_teleop"',
            'station = "a"',
            f"http_port = {self.http_port}",
            "lease_timeout_s = 1.0",
            "arm_speed_m_s = 0.1",
        ]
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
        self.bus = Bus.open("rov1", "teleop-stack-test", ZenohSettings(connect=(self.zenoh,)))
        self.lock = threading.Lock()
        self.sent: list[tuple[float, tuple[int, int, int, int]]] = []  # MANUAL_CONTROL out
        self.truth: list[Any] = []
        self.arm_truth: list[Any] = []
        self.arm_state: list[Any] = []
        self.telemetry: list[Any] = []
        self.health: dict[str, Health] = {}
        self.status: list[Any] = []  # station a's TeleopStatus
        self._mav = mavlink.MAVLink(None)
        self.bus.subscribe(topic("vehicle/mavlink"), self._on_packet)
        self.bus.subscribe(topic("sim/vehicle/truth"), self.truth.append)
        self.bus.subscribe(topic("sim/arm/truth"), self.arm_truth.append)
        self.bus.subscribe(topic("manipulator/state"), self.arm_state.append)
        self.bus.subscribe(topic("vehicle/telemetry"), self.telemetry.append)
        self.bus.subscribe(HEALTH, lambda h: self.health.__setitem__(h.service, h))
        self.bus.subscribe(topic("teleop/{station}/status"), self.status.append, station="a")

    def _on_packet(self, p: Any) -> None:
        if p.direction != "tx" or p.name != "MANUAL_CONTROL":
            return
        msg = self._mav.parse_buffer(p.data)
        for m in msg or []:
            with self.lock:
                self.sent.append((time.monotonic(), (m.x, m.y, m.z, m.r)))

    def sent_since(self, t: float) -> list[tuple[float, tuple[int, int, int, int]]]:
        with self.lock:
            return [(ts, a) for ts, a in self.sent if ts >= t]

    def first_sent(
        self, pred, since: float, timeout: float, what: str
    ) -> tuple[float, tuple[int, int, int, int]]:
        def check():
            return next(((ts, a) for ts, a in self.sent_since(since) if pred(a)), None)

        return wait_for(check, timeout, what=what)

    def pad(self, action: str = "set", **kw: Any) -> float:
        """Drive the virtual pad; returns when the pad took it (CLOCK_MONOTONIC)."""
        reply = self.bus.request(VPAD, VPadCommand(action=action, **kw), timeout=5.0, station="a")
        return float(reply.detail)

    def hold(self, button: str, seconds: float) -> None:
        self.pad(buttons={button: True})
        time.sleep(seconds)
        self.pad(buttons={button: False})

    def hold_until(
        self, button: str, predicate: Any, timeout: float, what: str, press_s: float = 5.0
    ) -> Any:
        """Keep ``button`` pressed until ``predicate()`` holds: a held action (arm) needs its
        hold time on the teleop's clock, which a loaded machine may start late. A held action
        fires once per press, so as an operator would, press again after ``press_s`` without
        the result (the first may have been refused, e.g. while the lease was changing)."""
        deadline = time.monotonic() + timeout
        while True:
            self.pad(buttons={button: True})
            try:
                left = deadline - time.monotonic()
                return wait_for(predicate, min(press_s, max(left, 0.0)), what=what)
            except AssertionError:
                if time.monotonic() >= deadline:
                    raise AssertionError(
                        f"timed out after {timeout} s waiting for {what}"
                    ) from None
            finally:
                self.pad(buttons={button: False})

    def pid(self, instance: str) -> int:
        return wait_for(
            lambda: (h := self.health.get("launcher")) and h.counters.get(f"pid.{instance}"),
            10,
            what=f"pid of {instance}",
        )

    def log(self, instance: str) -> str:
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
