"""The host side of the protocol (pure), against the simulated firmware."""

from services.manipulator.driver import DriverSession
from shared.messages.arm import HelloAck, MsgType, encode_frame
from sim.pneumatic.firmware import DriverFirmware, DriverParams


def pump(session: DriverSession, fw: DriverFirmware, t: float, wall: float | None = None):
    """One 10 ms round: host frames to the driver, driver frames back."""
    for frame in session.poll(t, wall):
        for reply in fw.receive(frame, t):
            session.receive(reply, t, wall)
    fw.step(t)
    session.receive(fw.readback_frame(), t, wall)


def test_handshake_then_connected_and_streaming():
    s, fw = DriverSession(), DriverFirmware(DriverParams(seed=2))
    assert s.poll(0.0) == [] and s.state == "disconnected"
    s.opened(0.0)
    (hello,) = s.poll(0.0)
    assert hello[2] == MsgType.HELLO and s.state == "handshaking"
    for reply in fw.receive(hello, 0.0):
        s.receive(reply, 0.0)
    assert s.connected and s.describe() == "firmware 1.0.0, protocol 1.0, 10 channels"
    fw.receive(s.setpoints([100e3, 0, 0, 50e3]), 0.0)
    for i in range(1, 50):
        fw.receive(s.setpoints([100e3, 0, 0, 50e3]), i * 0.01)
        pump(s, fw, i * 0.01)
    assert s.connected and abs(s.readback.pressures_pa[0] - 100e3) < 3e3 and "ARMED" in s.flags()


def test_silence_needs_both_clocks_and_a_watchdog_trip_rehandshakes():
    s, fw = DriverSession(readback_timeout_s=0.3), DriverFirmware()
    s.opened(0.0, 100.0)
    pump(s, fw, 0.0, 100.0)
    assert s.connected
    s.poll(1.0, 100.1)  # 1 s of sim time but 0.1 s of wall time: a sped-up sim, not a loss
    assert s.connected
    (hello,) = s.poll(1.0, 100.5)
    assert s.state == "handshaking" and "silent" in s.fault and hello[2] == MsgType.HELLO
    for reply in fw.receive(hello, 1.0):
        s.receive(reply, 1.0, 100.5)
    assert s.connected
    fw.step(2.0)  # the host sent nothing for 1 s: the driver's watchdog disarms it
    s.receive(fw.readback_frame(), 2.0)
    assert s.state == "handshaking" and "watchdog" in s.fault


def test_refusals_and_version_mismatch_are_reported():
    s = DriverSession()
    s.opened(0.0)
    s.receive(encode_frame(MsgType.HELLO_ACK, 1, HelloAck((2, 0), (9, 0, 0)).encode()), 0.0)
    assert s.state == "handshaking" and "protocol 2.0" in s.fault
    s.receive(encode_frame(MsgType.HELLO_ACK, 2, HelloAck((1, 3), (1, 0, 0)).encode()), 0.0)
    assert s.connected
    s.receive(encode_frame(MsgType.NAK, 3, bytes([7, MsgType.SETPOINTS, 3])), 0.1)
    assert s.state == "handshaking" and "not armed" in s.fault and s.naks == 1
    s.receive(encode_frame(MsgType.READBACK, 4, b"\x00"), 0.1)  # too short to decode
    assert s.decode_errors == 1 and "bad frame" in s.fault
    s.closed("unplugged")
    assert s.state == "disconnected" and s.poll(1.0) == []
