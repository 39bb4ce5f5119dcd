"""sim.vehicle under the launcher, in sim time: truth and injections on the bus, MAVLink outside.

A temp launch file runs sim.clock (10x) and sim.vehicle; the test joins the launch's Zenoh
network and flies the vehicle with pymavlink, as the vehicle service will.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil

from shared.bus import Bus, CommandInvalid, CommandRejected, ZenohSettings
from shared.messages import SimVehicleInject
from shared.runtime.launchfile import free_port
from shared.topics import CLOCK, HEALTH, topic
from sim.vehicle import modes
from tests.foundation.stack import REPO, wait_for
from tests.sim_vehicle.helpers import MavClient

M = mavutil.mavlink
TRUTH = topic("sim/vehicle/truth")
INJECT = topic("sim/vehicle/cmd/inject")
SPEED = 10.0


def _env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO)
    e.pop("SEAPICK_ZENOH_CONNECT", None)
    return e


@pytest.fixture
def launched(tmp_path):
    zenoh_ep = f"tcp/127.0.0.1:{free_port()}"
    mav_port = free_port()
    path = tmp_path / "sim.toml"
    path.write_text(f"""
[launch]
vehicle = "rov1"
simulation = true
speed = {SPEED}
[zenoh]
listen = ["{zenoh_ep}"]
[sim.clock]
[sim.vehicle]
mavlink = "tcpin:127.0.0.1:{mav_port}"
depth_m = 8.0
current_mps = 0.25
truth_rate_hz = 10.0
ardusub = {{ FS_LEAK_ENABLE = 2, FS_GCS_TIMEOUT = 4.0, FS_GCS_ENABLE = 3 }}
""")
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "launch",
            str(path),
            "--no-table",
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        env=_env(),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = Bus.open("rov1", "test", ZenohSettings(connect=(zenoh_ep,)))
    try:
        yield bus, mav_port, tmp_path
    finally:
        bus.close()
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            launcher.kill()
            launcher.communicate()


def connect(port: int) -> MavClient:
    """A GCS on the vehicle's TCP port, once the component listens there."""

    def try_connect():
        try:
            return MavClient(f"tcp:127.0.0.1:{port}")
        except OSError:
            return None

    return wait_for(try_connect, 30, interval=0.2, what="sim.vehicle's MAVLink port")


def test_component_in_sim_time_with_truth_injections_and_restart(launched):
    bus, port, tmp_path = launched
    truths = []
    lock = threading.Lock()
    clock_ns = [0]  # the newest sim/clock stamp heard

    def on_truth(msg):
        with lock:
            truths.append((clock_ns[0], msg))

    bus.subscribe(CLOCK, lambda m: clock_ns.__setitem__(0, m.stamp_ns))
    bus.subscribe(TRUTH, on_truth)
    c = connect(port)
    try:
        c.wait("HEARTBEAT", timeout=30)
        # stamped with the sim clock (10x, from the wall's time at launch), not the wall: a truth
        # stamped 10 s ahead of the wall comes (the wall's never would), and the clock reaches
        # it (not stamped ahead of sim time). No bound on how far behind: a starved process lags
        ahead = lambda: [m for _, m in truths if m.stamp_ns > time.time_ns() + 10 * 10**9]  # noqa: E731
        last = wait_for(ahead, 60, what="a truth stamped on sim time, ahead of the wall")[-1]
        wait_for(lambda: clock_ns[0] >= last.stamp_ns, 30, what="sim/clock at the truth's stamp")
        assert last.seabed_depth_m == 8.0 and last.mode == "MANUAL" and last.autopilot_up
        assert 0.1 < abs(complex(*last.current_ned_m_s[:2])) < 0.5, "the world's current"

        # bad requests are refused with a reason, nothing changes
        with pytest.raises(CommandRejected, match="nothing to inject"):
            bus.request(INJECT, SimVehicleInject(), timeout=5)
        with pytest.raises(CommandInvalid):
            bus.request(INJECT, SimVehicleInject(reboot_s=-1.0), timeout=5)

        # a leak with FS_LEAK_ENABLE = 2 (from the launch file's ardusub table): SURFACE
        c.heartbeats(0.05)
        time.sleep(0.3)
        assert c.arm() == M.MAV_RESULT_ACCEPTED
        assert c.set_mode(modes.ALT_HOLD) == M.MAV_RESULT_ACCEPTED
        n = c.count("HEARTBEAT")
        reply = bus.request(INJECT, SimVehicleInject(leak=True), timeout=5)
        assert "leak=True" in reply.detail
        c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.SURFACE, timeout=10, after=n)
        assert c.wait_text("Leak Detected")
        wait_for(lambda: truths[-1][1].leak, 5, what="truth reporting the leak")
        bus.request(INJECT, SimVehicleInject(leak=False), timeout=5)

        # the GCS is muted: FS_GCS_ENABLE = 3 takes it to depth hold after FS_GCS_TIMEOUT
        assert c.set_mode(modes.MANUAL) == M.MAV_RESULT_ACCEPTED
        bus.request(INJECT, SimVehicleInject(mute_gcs_s=30.0), timeout=5)
        hb = c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.ALT_HOLD, timeout=10)
        assert hb.system_status == M.MAV_STATE_CRITICAL
        assert c.wait_text("heartbeat lost")

        # an autopilot reboot: no MAVLink meanwhile, the TCP client is dropped, then a fresh boot
        bus.request(INJECT, SimVehicleInject(reboot_s=20.0), timeout=5)
        wait_for(lambda: not truths[-1][1].autopilot_up, 5, what="truth reporting the reboot")
    finally:
        c.close()
    c = connect(port)
    try:
        hb = c.wait("HEARTBEAT", timeout=10)
        assert hb.custom_mode == modes.MANUAL and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

        # killed: the launcher restarts the component; MAVLink comes back on the same port
        pids = []
        bus.subscribe(
            HEALTH,
            lambda h: pids.append(h.pid) if h.service == "sim.vehicle" else None,
            service="sim.vehicle",
        )
        pid = wait_for(lambda: pids[-1] if pids else None, 10, what="sim.vehicle's health")
        os.kill(pid, signal.SIGKILL)
    finally:
        c.close()
    wait_for(lambda: pids and pids[-1] != pid, 60, what="a new sim.vehicle process")
    c = connect(port)
    try:
        log = tmp_path / "logs" / "sim.vehicle.log"
        hb = c.wait("HEARTBEAT", timeout=40)
        assert hb.custom_mode == modes.MANUAL, log.read_text()
    finally:
        c.close()
