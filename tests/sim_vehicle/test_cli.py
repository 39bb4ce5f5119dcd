"""``seapick sim vehicle`` as a user runs it, flown by MAVProxy (a real third-party GCS)."""

from __future__ import annotations

import os
import queue
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from shared.runtime.launchfile import free_port
from sim.vehicle import modes
from tests.foundation.stack import REPO, wait_for
from tests.sim_vehicle.helpers import MavClient

SEAPICK = [sys.executable, "-m", "shared.cli"]
MAVPROXY = str(Path(sys.executable).with_name("mavproxy.py"))


def _env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO)
    return e


def seapick(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SEAPICK, *args], capture_output=True, text=True, env=_env(), cwd=REPO, timeout=timeout
    )


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (["--mavlink", "serial:/dev/ttyS0"], "bad MAVLink endpoint"),
        (["--mavlink", "tcpin:127.0.0.1:99999"], "not 1..65535"),
        (["--speed", "0"], "argument --speed: must be > 0 and <= 1000 x, got 0"),
        (["--seabed", "-3"], "argument --seabed: must be within 1..100 m, got -3"),
        (["--set", "physics_hz=50"], "physics_hz: unknown key"),
        (["--set", "start_depth_m=deep"], "start_depth_m: expected a number"),
        (["--param", "FS_GCS_ENABLED=1"], "unknown ArduSub parameter 'FS_GCS_ENABLED'"),
    ],
)
def test_bad_arguments_are_refused_with_the_reason(args, reason):
    out = seapick("sim", "vehicle", *args)
    assert out.returncode == 2, out.stderr
    assert reason in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_a_port_in_use_is_refused_with_the_reason():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        out = seapick("sim", "vehicle", "--mavlink", f"tcpin:127.0.0.1:{s.getsockname()[1]}")
    assert out.returncode == 2 and "cannot open MAVLink endpoint" in out.stderr, out.stderr


def test_help_lists_the_parts_and_the_options():
    out = seapick("sim", "--help")
    assert out.returncode == 0 and "vehicle" in out.stdout
    out = seapick("sim", "vehicle", "--help")
    assert out.returncode == 0 and "--mavlink" in out.stdout and "--current" in out.stdout


@pytest.fixture
def standalone():
    port = free_port()
    proc = subprocess.Popen(
        [
            *SEAPICK,
            "sim",
            "vehicle",
            "--mavlink",
            f"tcpin:127.0.0.1:{port}",
            "--speed",
            "4",
            "--seabed",
            "12",
            "--current",
            "0.3",
            "--quiet",
            "--param",
            "FS_GCS_TIMEOUT=60",
        ],
        env=_env(),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )

    def listening():
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return True
        except OSError:
            return proc.poll() is not None

    wait_for(listening, 30, interval=0.1, what="seapick sim vehicle listening")
    assert proc.poll() is None, proc.stdout.read()
    yield port
    proc.terminate()
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    assert "simulated ArduSub on tcpin:127.0.0.1" in out and "seabed 12 m" in out


class MavProxy:
    """mavproxy.py with its console on pipes: commands in, lines out."""

    def __init__(self, port: int, state_dir: Path) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                MAVPROXY,
                f"--master=tcp:127.0.0.1:{port}",
                "--nodtr",
                f"--state-basedir={state_dir}",
                "--default-modules=mode,arm,param,cmdlong",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=_env(),
            cwd=state_dir,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip())

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, fragment: str, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            if fragment in line:
                return line
        raise AssertionError(
            f"MAVProxy never printed {fragment!r}; it printed:\n" + "\n".join(self.seen)
        )

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


def test_mavproxy_connects_shows_the_modes_arms_and_changes_mode(standalone, tmp_path):
    mp = MavProxy(standalone, tmp_path)
    watcher = MavClient(f"tcp:127.0.0.1:{standalone}", sysid=250)  # a second client, to check
    try:
        mp.expect("Detected vehicle 1:1")
        mp.expect("Mode MANUAL")
        mp.expect("Received")  # the parameters, once its FTP attempt is refused
        mp.send("mode")
        modes_line = mp.expect("Available modes:")
        for name in ("MANUAL", "STABILIZE", "ALT_HOLD", "POSHOLD", "SURFACE", "GUIDED"):
            assert name in modes_line
        mp.send("arm throttle")
        mp.expect("ARMED")
        watcher.wait(
            "HEARTBEAT",
            lambda m: m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
            timeout=10,
        )
        mp.send("mode ALT_HOLD")
        mp.expect("Mode ALT_HOLD")
        watcher.wait("HEARTBEAT", lambda m: m.custom_mode == modes.ALT_HOLD, timeout=10)
        mp.send("param show FS_GCS_ENABLE")
        mp.expect("FS_GCS_ENABLE")
    finally:
        watcher.close()
        mp.close()
