"""The simulated driver's firmware (pure): handshake, PID and valves, cap, watchdog, rejects."""

import numpy as np
import pytest

from shared.messages.arm import (
    CHANNELS,
    DriverStats,
    FrameParser,
    HelloAck,
    MsgType,
    Nak,
    NakReason,
    Readback,
    Status,
    encode_frame,
    encode_hello,
    encode_setpoints,
)
from sim.pneumatic.firmware import DriverFirmware, DriverParams


class Host:
    """Sends frames to a firmware and decodes its replies."""

    def __init__(self, fw: DriverFirmware) -> None:
        self.fw, self.seq, self.parser = fw, 0, FrameParser()

    def send(self, kind, payload=b"", raw: bytes | None = None):
        self.seq += 1
        data = raw if raw is not None else encode_frame(kind, self.seq, payload)
        return [f for r in self.fw.receive(data, self.fw.time_s) for f in self.parser.feed(r)]

    def hello(self):
        (ack,) = self.send(MsgType.HELLO, encode_hello())
        assert ack.type == MsgType.HELLO_ACK
        return HelloAck.decode(ack.payload)

    def run(self, seconds, keepalive=None, dt=0.01):
        """Step the firmware, re-sending ``keepalive`` setpoints every 20 ms (50 Hz)."""
        t_end = self.fw.time_s + seconds
        next_send = self.fw.time_s
        while self.fw.time_s < t_end - 1e-12:
            if keepalive is not None and self.fw.time_s >= next_send:
                self.send(MsgType.SETPOINTS, encode_setpoints(keepalive))
                next_send += 0.02
            self.fw.step(min(self.fw.time_s + dt, t_end))


@pytest.fixture
def host():
    return Host(DriverFirmware(DriverParams(seed=3)))


def test_handshake_arms_and_reports_the_capabilities(host):
    assert not host.fw.armed and host.fw.vented
    ack = host.hello()
    assert ack.protocol == (1, 0) and ack.channels == CHANNELS
    assert ack.max_pressure_pa == 500e3 and ack.watchdog_ms == 500 and ack.readback_hz == 100
    assert host.fw.armed


def test_setpoints_before_the_handshake_or_of_another_version_are_refused(host):
    (nak,) = host.send(MsgType.SETPOINTS, encode_setpoints([100e3]))
    assert Nak.decode(nak.payload).reason == NakReason.NOT_ARMED
    (nak,) = host.send(MsgType.HELLO, bytes([2, 0]))
    assert Nak.decode(nak.payload).reason == NakReason.VERSION
    assert not host.fw.armed and np.all(host.fw.setpoint_pa == 0)
    (nak,) = host.send(0x55, b"")
    assert Nak.decode(nak.payload).reason == NakReason.UNKNOWN_TYPE


def test_pid_reaches_the_setpoints_like_a_100_ms_valve_without_overshoot(host):
    host.hello()
    target = np.array([100e3, 300e3, 20e3, 0, 250e3] + [0] * 5)
    host.send(MsgType.SETPOINTS, encode_setpoints(target))
    peaks = np.zeros(CHANNELS)
    host.run(0.1, keepalive=target)
    frac = host.fw.pressure_pa[:2] / target[:2]
    assert np.all((frac > 0.6) & (frac < 0.95)), frac  # first order, tau ~ 70-100 ms
    for _ in range(40):
        host.run(0.02, keepalive=target)
        peaks = np.maximum(peaks, host.fw.pressure_pa)
    assert np.all(np.abs(host.fw.pressure_pa - target) < 1.5e3), host.fw.pressure_pa - target
    assert np.all(peaks[:3] < target[:3] * 1.02 + 1e3)  # no overshoot


def test_pressures_are_capped_at_500_kpa_even_with_a_strong_valve():
    fw = DriverFirmware(DriverParams(valve_gain_error=0.2, seed=5))
    h = Host(fw)
    h.hello()
    sp = [500e3] * CHANNELS
    top = 0.0
    for _ in range(50):
        h.run(0.02, keepalive=sp)
        top = max(top, float(fw.pressure_pa.max()))
    assert top <= 500e3
    weak = fw.gain < 1.0
    assert weak.any() and fw.status & Status.SATURATED  # a weak valve cannot reach 500 kPa


def test_watchdog_vents_within_500_ms_of_the_last_valid_frame(host):
    host.hello()
    host.run(0.3, keepalive=[200e3] * 4)
    last = host.fw.last_valid_s
    host.run(0.49 - (host.fw.time_s - last))
    assert not host.fw.vented
    host.run(0.02)
    assert host.fw.vented and host.fw.vent_reason == "watchdog" and not host.fw.armed
    assert 0.5 <= host.fw.last_watchdog_delay_s <= 0.505  # checked every 5 ms
    assert host.fw.status & Status.WATCHDOG and host.fw.watchdog_trips == 1
    host.run(0.3)
    assert host.fw.pressure_pa.max() < 20e3  # exhausting with the valve's time constant
    (nak,) = host.send(MsgType.SETPOINTS, encode_setpoints([100e3]))
    assert Nak.decode(nak.payload).reason == NakReason.NOT_ARMED  # a new HELLO is needed


def test_corrupt_truncated_and_out_of_range_frames_are_counted_never_acted_on(host):
    host.hello()
    host.run(0.1, keepalive=[50e3] * 4)
    before = host.fw.setpoint_pa.copy()
    good = encode_frame(MsgType.SETPOINTS, 99, encode_setpoints([400e3] * 4))
    flipped = bytearray(good)
    flipped[6] ^= 0x10
    host.send(None, raw=bytes(flipped))
    host.send(None, raw=good[:9])  # truncated, then nothing
    (nak,) = host.send(None, raw=encode_frame(MsgType.SETPOINTS, 98, bytes.fromhex("ffff")))
    assert Nak.decode(nak.payload).reason == NakReason.OUT_OF_RANGE
    (nak,) = host.send(MsgType.SETPOINTS, b"\x01\x02\x03")
    assert Nak.decode(nak.payload).reason == NakReason.BAD_PAYLOAD
    assert np.array_equal(host.fw.setpoint_pa, before)
    assert host.fw.parser.bad_crc == 2 and host.fw.refused == 2  # flipped + truncated; 2 NAKs
    # rejected frames do not feed the watchdog
    host.run(0.52)
    assert host.fw.vented and host.fw.vent_reason == "watchdog"


def test_vent_command_and_the_frames_back(host):
    host.hello()
    host.run(0.2, keepalive=[80e3] * 4)
    host.send(MsgType.VENT)
    assert host.fw.vented and host.fw.vent_reason == "command" and host.fw.armed
    rb = Readback.decode(host.parser.feed(host.fw.readback_frame())[0].payload)
    assert rb.status & Status.VENTED and rb.status & Status.ARMED and rb.ack_seq == host.seq
    assert (
        len(rb.pressures_pa) == CHANNELS and abs(rb.pressures_pa[0] - host.fw.pressure_pa[0]) < 2e3
    )
    host.send(None, raw=b"\x00\x01garbage")
    stats = DriverStats.decode(host.parser.feed(host.fw.stats_frame())[0].payload)
    assert stats.rx_ok == host.fw.frames_ok and stats.uptime_ms == pytest.approx(200, abs=25)
