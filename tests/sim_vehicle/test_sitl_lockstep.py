"""sim.vehicle's ardusub-sitl mode without the firmware: the lockstep exchange against a peer
that behaves as SITL does on a real UDP socket (sends a servo packet, blocks for the answer,
advances by the answer's timestamp), SITL's parameters and its process stopped by PID."""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from pathlib import Path

import pytest

from shared.bus import Reject
from shared.config import ConfigError
from shared.messages import SimVehicleInject
from shared.sitl import free_instance, json_port, mavlink_endpoint, resolve_launcher
from sim.vehicle import PARAMS
from sim.vehicle.json_backend import JsonPhysics, ServoPacket, encode_servos
from sim.vehicle.physics import BodyState
from sim.vehicle.simulator import uniform_environment
from sim.vehicle.sitl_lockstep import SitlExchange, SitlGone, SitlProcess, parm_lines
from sim.vehicle.sitl_service import apply_injection, sitl_truth
from tests.foundation.stack import wait_for

RATE = 400
T0_NS = 1_767_225_600 * 10**9  # the lockstep epoch: the caller's time is epoch nanoseconds
TICK_NS = 50_000_000


class FakeSitl:
    """SITL's side of the JSON interface: packet n, wait for its answer, packet n + 1, ..."""

    def __init__(self, port: int, start: bool = True, pwm: int = 1500, packets: int = -1) -> None:
        self.port, self.pwm, self.packets = port, pwm, packets  # packets: then silent
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.sent = 0
        self.times: list[float] = []
        self.go = threading.Event()
        self.stop = threading.Event()
        if start:
            self.go.set()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def send(self, count: int) -> None:
        pwm = tuple([self.pwm] * 6 + [0] * 10)
        self.sock.sendto(encode_servos(ServoPacket(RATE, count, pwm)), ("127.0.0.1", self.port))

    def _run(self) -> None:
        self.go.wait()
        while not self.stop.is_set() and self.sent != self.packets:
            self.sent += 1  # counted before it goes: the exchange may hold it at once
            self.send(self.sent - 1)
            while not self.stop.is_set():
                try:
                    data, _ = self.sock.recvfrom(4096)
                except TimeoutError:
                    continue
                self.times.append(json.loads(data)["timestamp"])
                break

    def close(self) -> None:
        self.stop.set()
        self.go.set()
        self.thread.join(5)
        self.sock.close()


@pytest.fixture
def exchange_factory():
    made: list = []

    def make(**kw):
        physics = JsonPhysics(
            start=BodyState(down_m=2.0), environment=uniform_environment((0.0, 0.0, 0.0), 10.0)
        )
        ex = SitlExchange(physics, json_port(free_instance(range(250, 256))), **kw)
        made.append(ex)
        return ex

    yield make
    for ex in made:
        ex.close()


def test_each_step_runs_the_firmware_up_to_the_tick_and_holds_its_next_packet(exchange_factory):
    gcs = [False]  # a GCS on SITL's serial0
    ex = exchange_factory(expect_first=lambda: gcs[0])
    assert ex.step(T0_NS) == 0 and not ex.booted  # SITL not running yet: time goes on
    sitl = FakeSitl(ex.port)
    gcs[0] = True
    try:
        assert ex.step(T0_NS + TICK_NS) == 0 and ex.booted and ex.locked  # its time 0
        for k in range(1, 4):
            assert ex.step(T0_NS + (k + 1) * TICK_NS) == RATE * TICK_NS // 10**9
            # the answers' timestamps are the ticks' times from boot; SITL's next packet sent,
            # unanswered: the firmware is frozen between ticks
            assert sitl.times[-1] == pytest.approx(k * 0.05, abs=1e-9)
            assert sitl.sent == len(sitl.times) + 1 and ex.pending is not None
        assert len(sitl.times) == 60 and ex.counters["packets"] == 60
        assert ex.step(T0_NS + 4 * TICK_NS) == 0  # the same time again: nothing to do
    finally:
        sitl.close()


def test_before_a_gcs_is_on_serial0_a_silent_sitl_does_not_hold_time(exchange_factory):
    ex = exchange_factory()  # no GCS: SITL may stop sending at any time (it waits for one)
    sitl = FakeSitl(ex.port, packets=3)
    try:
        wait_for(ex.poll, 20, interval=0.01)
        assert ex.step(T0_NS) == 0 and ex.booted and not ex.locked
        answered, k, end = 0, 1, time.monotonic() + 20
        while answered < 3 and time.monotonic() < end:
            answered += ex.step(T0_NS + k * TICK_NS)  # each returns: no packet, no wait
            k += 1
        assert answered == 3 and ex.physics.t == pytest.approx(3 / RATE)
        assert ex.step(T0_NS + (k + 1) * TICK_NS) == 0 and ex.pending is None
    finally:
        sitl.close()


def test_a_re_sent_packet_is_answered_again_and_a_re_sent_held_one_is_not_stepped(
    exchange_factory,
):
    ex = exchange_factory()
    peer = FakeSitl(ex.port, start=False)
    try:
        peer.send(0)
        wait_for(ex.poll, 20, interval=0.01)
        ex.step(T0_NS)
        peer.send(0)  # SITL re-sends the frame we hold (it waited 10 s wall)
        time.sleep(0.1)
        threading.Timer(0.3, peer.send, (1,)).start()  # once it has the answer
        # answering frame 0 steps once; frame 0 again is dropped, frame 1 is held
        assert ex.advance_to(1.0 / RATE) == 1
        assert ex.pending[0].frame_count == 1 and ex.counters["duplicates"] == 1
        first = peer.sock.recvfrom(4096)[0]
        ex._last = (1, first)  # as if frame 1 had been answered and the answer lost
        ex.pending = None
        peer.send(1)
        assert ex.poll() is False and ex.counters["resent"] == 1
        assert peer.sock.recvfrom(4096)[0] == first
        peer.sock.sendto(b"not a servo packet", ("127.0.0.1", ex.port))
        assert ex.poll() is False and ex.counters["bad"] == 1
    finally:
        peer.close()


def test_once_a_gcs_is_on_serial0_the_step_waits_for_the_first_packet(exchange_factory):
    ex = exchange_factory(expect_first=lambda: True)
    sitl = FakeSitl(ex.port, start=False)
    try:
        threading.Timer(0.3, sitl.go.set).start()
        assert ex.step(T0_NS) == 0 and ex.booted and ex.pending is not None
    finally:
        sitl.close()


def test_a_step_waiting_for_a_sitl_that_exited_says_so(exchange_factory):
    ex = exchange_factory(alive=lambda: 1, expect_first=lambda: True)
    with pytest.raises(SitlGone, match="exited with status 1"):
        ex.step(T0_NS)


def config(**kw):
    return PARAMS.load({"autopilot": "ardusub-sitl", **kw}, "test")


def test_the_firmware_s_parameters_and_its_process_stopped_by_pid(tmp_path):
    conf = config(ardusub={"FS_GCS_ENABLE": 3}, sitl_instance=7, sitl_rate_hz=800)
    assert parm_lines(conf) == "SIM_RATE_HZ 800\nFS_GCS_ENABLE 3\n"
    launcher = tmp_path / "run"  # a stand-in that stays up like SITL
    launcher.write_text("#!/bin/sh\nexec sleep 60\n")
    launcher.chmod(0o755)
    (tmp_path / "sub.parm").write_text("")
    sitl = SitlProcess(launcher, conf, tmp_path / "work")
    assert sitl.env["MODEL"] == "JSON" and sitl.env["INSTANCE"] == "7"
    assert sitl.env["SITL_HOME"] == "38.87,121.6,0,0" and sitl.json_port == 9072
    assert sitl.args[1] == "--defaults" and sitl.args[2].endswith("work/seapick.parm")
    # a vehicle with a DVL: the firmware gets a position source (EKF3 external navigation)
    assert "ardusub_extnav.parm" in sitl.args[2] and sitl.args[3:] == ["--serial5=sim:vicon:"]
    without = SitlProcess(launcher, config(dvl=False), tmp_path / "work2")
    assert "ardusub_extnav.parm" not in without.args[2] and len(without.args) == 3
    sitl.start()
    try:
        assert sitl.status() is None and sitl.pid > 0
        os.kill(sitl.pid, 0)
    finally:
        sitl.stop()
    assert sitl.status() is not None
    with pytest.raises(ProcessLookupError):
        os.kill(sitl.pid, 0)


def test_the_mode_is_one_setting_and_a_missing_launcher_names_what_to_set(monkeypatch, tmp_path):
    assert PARAMS.load({}, "test")["autopilot"] == "twin"
    with pytest.raises(ConfigError, match="autopilot"):
        PARAMS.load({"autopilot": "sitl"}, "test")
    monkeypatch.delenv("ARDUSUB_SITL", raising=False)
    with pytest.raises(ValueError, match="set ARDUSUB_SITL") as info:
        resolve_launcher("")
    assert "\n" not in str(info.value)
    monkeypatch.setenv("ARDUSUB_SITL", str(tmp_path / "nothing"))
    with pytest.raises(ValueError, match="ARDUSUB_SITL = .*nothing: not an executable"):
        resolve_launcher("")
    assert mavlink_endpoint(3) == "tcp:127.0.0.1:5790"
    with pytest.raises(ValueError, match="instance 256"):
        json_port(256)
    assert Path(__file__).exists()


def test_injections_the_physics_can_do_and_the_firmware_s_own_refused():
    physics = JsonPhysics(
        start=BodyState(down_m=2.0), environment=uniform_environment((0.0, 0.0, 0.0), 10.0)
    )
    done = apply_injection(
        physics, SimVehicleInject(current_ned_m_s=(0.5, 0.0, 0.0), teleport_ned_m=(1.0, 2.0, 3.0))
    )
    assert "current" in done.detail and "teleport" in done.detail
    s = physics.physics.state
    assert (s.north_m, s.east_m, s.down_m) == (1.0, 2.0, 3.0)
    assert physics.physics.current_ned == (0.5, 0.0, 0.0)
    truth = sitl_truth(physics, 7, True)
    assert truth.position_ned_m == (1.0, 2.0, 3.0) and truth.altitude_m == 7.0
    assert truth.autopilot_up and not truth.armed
    with pytest.raises(Reject, match="not with the ardusub-sitl autopilot: leak, reboot_s"):
        apply_injection(physics, SimVehicleInject(leak=True, reboot_s=1.0))
    with pytest.raises(Reject, match="nothing to inject"):
        apply_injection(physics, SimVehicleInject())
