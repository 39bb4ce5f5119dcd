"""The link layer: endpoint strings, the codec on garbage, real UDP and TCP transports."""

from __future__ import annotations

import socket
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.core import CoreSettings, VehicleCore
from services.vehicle.link import Codec, Endpoint, TransportClosed, make_transport, parse_endpoint
from shared.runtime.launchfile import free_port


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("udpin:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550)),
        ("udp:127.0.0.1:14550", Endpoint("udpin", "127.0.0.1", 14550)),
        ("udpout:192.168.2.2:14550", Endpoint("udpout", "192.168.2.2", 14550)),
        ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
        ("tcpin:0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760)),
        ("/dev/ttyACM0", Endpoint("serial", device="/dev/ttyACM0", baud=57600)),
        ("serial:/dev/ttyUSB0:921600", Endpoint("serial", device="/dev/ttyUSB0", baud=921600)),
        ("/dev/ttyACM0,115200", Endpoint("serial", device="/dev/ttyACM0", baud=115200)),
    ],
)
def test_endpoints(text, want):
    assert parse_endpoint(text, baud=57600) == want


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("tcp:localhost", "expected HOST:PORT"),
        ("udpin:0.0.0.0:70000", "port in 1..65535"),
        ("http://x:1", "expected udpin:/udpout:/tcp:/tcpin:HOST:PORT or serial:DEVICE"),
        ("serial:/dev/ttyS0:fast", "baud rate 'fast' is not a number"),
    ],
)
def test_bad_endpoints_say_what_is_wrong(text, why):
    with pytest.raises(ValueError, match=why):
        parse_endpoint(text)


def heartbeat_frame(codec: Codec) -> bytes:
    return codec.encode(mavlink.MAVLink_heartbeat_message(12, 3, 81, 19, 3, 3))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=300), st.just(b"HB")), max_size=12))
def test_garbage_never_raises_and_good_frames_still_get_through(chunks):
    tx, rx = Codec(1, 1), Codec(255, 190)
    core = VehicleCore(CoreSettings())
    good = 0
    for chunk in chunks:
        data = heartbeat_frame(tx) if chunk == b"HB" else chunk
        for msg in rx.decode(data):
            core.receive(msg, 1.0)
            good += msg.get_type() == "HEARTBEAT"
    # a garbage header can swallow the frame after it, never crash; a clean frame afterwards parses
    rx.reset()
    assert [m.get_type() for m in rx.decode(heartbeat_frame(tx) + heartbeat_frame(tx))] == [
        "HEARTBEAT"
    ] * 2
    assert good <= sum(c == b"HB" for c in chunks)


def test_codec_counts_bad_bytes_and_keeps_sequence_numbers():
    tx, rx = Codec(1, 1), Codec(255, 190)
    frames = [heartbeat_frame(tx) for _ in range(3)]
    assert [f[4] for f in frames] == [0, 1, 2]  # MAVLink 2 seq byte
    corrupt = bytearray(frames[1])
    corrupt[-1] ^= 0xFF
    msgs = rx.decode(frames[0] + bytes(corrupt) + frames[2])
    assert len(msgs) == 2 and rx.bad >= 1


def test_udp_transports_talk_and_udpin_answers_the_last_sender():
    port = free_port()
    server = make_transport(parse_endpoint(f"udpin:127.0.0.1:{port}"))
    client = make_transport(parse_endpoint(f"udpout:127.0.0.1:{port}"))
    server.open(), client.open()
    try:
        assert not server.write(b"nobody yet")  # udpin knows no peer before it hears one
        assert client.write(b"ping")
        data = _read_until(server)
        assert data == b"ping" and server.write(b"pong")
        assert _read_until(client) == b"pong"
    finally:
        server.close(), client.close()


def test_tcp_transport_raises_closed_when_the_peer_goes():
    port = free_port()
    listener = socket.socket()
    listener.bind(("127.0.0.1", port))
    listener.listen(1)
    client = make_transport(parse_endpoint(f"tcp:127.0.0.1:{port}"))
    client.open()
    conn, _ = listener.accept()
    try:
        conn.sendall(b"abc")
        assert _read_until(client) == b"abc"
        conn.close()
        with pytest.raises(TransportClosed, match="closed by the autopilot"):
            for _ in range(100):
                client.read()
                time.sleep(0.01)
    finally:
        client.close(), listener.close()


def test_tcp_to_nobody_fails_to_open():
    client = make_transport(parse_endpoint(f"tcp:127.0.0.1:{free_port()}"))
    with pytest.raises(OSError):
        client.open()


def _read_until(transport, timeout: float = 2.0) -> bytes:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        data = transport.read()
        if data:
            return data
        time.sleep(0.005)
    raise AssertionError("nothing read")
