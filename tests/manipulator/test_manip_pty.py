"""The simulated driver as a serial device: a real sim.pneumatic process, its pty opened with
pyserial by the test acting as the host, its truth on the bus."""

import os
import time

import numpy as np
import pytest
import serial

from shared.bus import Bus, ZenohSettings
from shared.messages import PneumaticInject
from shared.messages.arm import (
    FrameParser,
    HelloAck,
    MsgType,
    Readback,
    Status,
    encode_frame,
    encode_hello,
    encode_setpoints,
)
from shared.topics import topic
from tests.manipulator.conftest import Procs, wait_for

TRUTH = topic("sim/pneumatic/truth")
INJECT = topic("sim/pneumatic/inject")
SETPOINTS = [120e3, 60e3, 0.0, 250e3, 40e3]


OPEN: list[serial.Serial] = []


class Host:
    def __init__(self, path: str) -> None:
        self.ser = serial.Serial(path, 115200, timeout=0)
        OPEN.append(self.ser)
        self.parser, self.seq = FrameParser(), 0

    def send(self, kind, payload=b"", raw=None):
        self.seq = (self.seq + 1) & 0xFF
        self.ser.write(raw if raw is not None else encode_frame(kind, self.seq, payload))

    def frames(self):
        return self.parser.feed(self.ser.read(4096))

    def handshake(self) -> HelloAck:
        self.send(MsgType.HELLO, encode_hello())
        ack = wait_for(
            lambda: next((f for f in self.frames() if f.type == MsgType.HELLO_ACK), None),
            5,
            "HELLO_ACK",
        )
        return HelloAck.decode(ack.payload)

    def stream(self, seconds: float, values=SETPOINTS) -> list[Readback]:
        """SETPOINTS at 50 Hz for ``seconds``; returns the READBACKs received meanwhile."""
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(MsgType.SETPOINTS, encode_setpoints(values))
            time.sleep(0.02)
            out += [Readback.decode(f.payload) for f in self.frames() if f.type == MsgType.READBACK]
        return out


@pytest.fixture
def driver(router, tmp_path):
    procs = Procs(router, tmp_path)
    path = str(tmp_path / "pneumatic")
    procs.start("sim.pneumatic", "sim.pneumatic", {"port": path})
    bus = Bus.open("rov1", "test", ZenohSettings(connect=(router,)))
    truths = []
    bus.subscribe(TRUTH, truths.append)
    try:
        wait_for(lambda: os.path.exists(path) and truths, 15, "the pty and the driver's truth")
        yield path, bus, truths
    finally:
        while OPEN:
            OPEN.pop().close()
        procs.stop_all()
        bus.close()


def test_handshake_then_pressures_follow_the_setpoints(driver):
    path, _bus, truths = driver
    host = Host(path)
    ack = host.handshake()
    assert ack.protocol == (1, 0) and ack.firmware == (1, 0, 0) and ack.channels == 10
    t0 = time.monotonic()
    readbacks = host.stream(1.0)
    assert len(readbacks) / (time.monotonic() - t0) >= 50.0  # measured pressures at >= 50 Hz
    last = readbacks[-1]
    assert last.status & Status.ARMED and not last.status & Status.VENTED
    assert np.allclose(last.pressures_pa[:5], SETPOINTS, atol=3e3)
    t = wait_for(lambda: truths[-1].frames_ok > 40 and truths[-1], 5, "truth")
    assert t.setpoints_pa[:5] == SETPOINTS and t.armed and not t.vented


def test_corrupt_and_truncated_frames_are_counted_never_acted_on(driver):
    path, _bus, truths = driver
    host = Host(path)
    host.handshake()
    host.stream(0.3)
    rejected = truths[-1].frames_rejected
    bad = bytearray(encode_frame(MsgType.SETPOINTS, 77, encode_setpoints([400e3] * 5)))
    bad[5] ^= 0x40
    host.send(None, raw=bytes(bad))
    host.send(None, raw=encode_frame(MsgType.SETPOINTS, 78, encode_setpoints([400e3] * 5))[:8])
    host.send(None, raw=b"\x00\xffnoise\xa5")
    host.stream(0.3)
    t = wait_for(lambda: truths[-1].frames_rejected >= rejected + 2 and truths[-1], 5, "rejects")
    assert t.setpoints_pa[:5] == SETPOINTS and max(t.pressures_pa) < 300e3
    assert t.counters["bad_crc"] >= 2 and t.counters["garbage_bytes"] > 0


def test_watchdog_vents_when_the_host_goes_quiet(driver):
    path, _bus, truths = driver
    host = Host(path)
    host.handshake()
    host.stream(0.5)
    quiet = time.monotonic()
    t = wait_for(lambda: truths[-1].vent_reason == "watchdog" and truths[-1], 5, "watchdog vent")
    assert 0.5 <= t.last_watchdog_delay_s <= 0.505 and not t.armed
    assert time.monotonic() - quiet < 1.5
    rb = [Readback.decode(f.payload) for f in host.frames() if f.type == MsgType.READBACK][-1]
    assert (
        rb.status & Status.WATCHDOG and rb.status & Status.VENTED and not rb.status & Status.ARMED
    )
    wait_for(lambda: max(truths[-1].pressures_pa) < 5e3, 5, "channels exhausted")


def test_unplug_fails_the_host_and_replug_makes_a_new_port(driver):
    path, bus, truths = driver
    host = Host(path)
    host.handshake()
    bus.request(INJECT, PneumaticInject(action="unplug"))
    assert not os.path.exists(path)

    def read_fails():
        try:
            host.ser.read(100)
        except serial.SerialException:
            return True
        return False

    wait_for(read_fails, 5, "the host's read to fail like a USB unplug")
    bus.request(INJECT, PneumaticInject(action="replug"))
    assert os.path.exists(path)
    again = Host(path)
    assert again.handshake().channels == 10
