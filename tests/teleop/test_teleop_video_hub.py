"""H.264 for the page: the hub's order (every unit while a viewer keeps up, a viewer behind
skips to a keyframe, never to a P-frame) and the page server's WebSocket on a real socket: a
viewer that stops reading skips to a keyframe and holds the other viewer up in nothing;
a WebSocket from another origin is refused."""

from __future__ import annotations

import asyncio
import base64
import os
import socket
import struct
import threading

import pytest

from services.teleop.web.video import HEADER, KEYFRAME, Cursor, VideoHub
from tests.teleop.test_teleop_web import Served, raw, request

SPS_PPS = b"\x00\x00\x00\x01\x67\x42\xc0\x0b\x00\x00\x00\x01\x68\xce"


def unit(n: int, key: bool, size: int = 64) -> bytes:
    """An access unit numbered ``n`` (its payload: the byte n, never a start code)."""
    body = bytes([n % 250 + 1]) * size
    return SPS_PPS + b"\x00\x00\x00\x01\x65" + body if key else b"\x00\x00\x00\x01\x41" + body


def take(hub: VideoHub, cursor: Cursor) -> list[int]:
    """The units the viewer gets now (without waiting for more)."""

    async def units() -> list[int]:
        out = []
        while hub.pick("top", cursor) is not None:
            out.append((await hub.next("top", cursor)).n)
        return out

    # on a loop of its own thread: an earlier page test's browser (Playwright's sync API)
    # may still run a loop on this one
    got: list[list[int]] = []
    worker = threading.Thread(target=lambda: got.append(asyncio.run(units())))
    worker.start()
    worker.join(30)
    assert got, "the hub's units did not come"
    return got[0]


def test_a_viewer_gets_every_unit_in_order_while_it_keeps_up():
    hub = VideoHub(keep=30, max_lag=5)
    cursor = Cursor()
    for n in range(1, 4):
        hub.put("top", unit(n, n == 3), n * 1000)
    assert take(hub, cursor) == [3]  # a new viewer starts at the newest keyframe
    for n in range(4, 20):
        hub.put("top", unit(n, n % 10 == 0), n * 1000)
        assert take(hub, cursor) == [n]
    assert cursor.skipped == 0 and cursor.sent == 17


def test_a_viewer_behind_skips_to_the_newest_keyframe_or_waits_for_the_next():
    hub = VideoHub(keep=30, max_lag=5)
    cursor = Cursor()
    hub.put("top", unit(1, True), 0)
    assert take(hub, cursor) == [1]
    for n in range(2, 14):  # 12 behind, keyframe at 11
        hub.put("top", unit(n, n == 11), 0)
    assert take(hub, cursor) == [11, 12, 13]
    assert cursor.skipped == 9
    for n in range(14, 22):  # 8 behind, no keyframe among them: nothing until one comes
        hub.put("top", unit(n, False), 0)
    assert take(hub, cursor) == []
    hub.put("top", unit(22, True), 0)
    hub.put("top", unit(23, False), 0)
    assert take(hub, cursor) == [22, 23]
    # a viewer with no keyframe yet gets none of the P-frames
    late = Cursor()
    hub2 = VideoHub(keep=30, max_lag=5)
    hub2.put("top", unit(1, False), 0)
    assert hub2.pick("top", late) is None
    with pytest.raises(ValueError, match="max_lag"):
        VideoHub(keep=10, max_lag=10)


# -- the WebSocket on a real socket ---------------------------------------------------------
def ws_connect(port: int, rcvbuf: int = 1 << 20, origin: str | None = None) -> socket.socket:
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.settimeout(20)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    headers = ["Upgrade: websocket", "Connection: Upgrade", f"Sec-WebSocket-Key: {key}"]
    headers.append("Sec-WebSocket-Version: 13")
    if origin:
        headers.append(f"Origin: {origin}")
    head = ["GET /camera/top.h264 HTTP/1.1", f"Host: 127.0.0.1:{port}", *headers, "", ""]
    sock.sendall("\r\n".join(head).encode())
    answer = b""
    while b"\r\n\r\n" not in answer:
        answer += sock.recv(1)
    assert answer.startswith(b"HTTP/1.1 101"), answer
    return sock


def recv_exact(sock: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        assert chunk, "the stream ended"
        out += chunk
    return out


def ws_message(sock: socket.socket) -> tuple[bool, bytes]:
    """One server-to-client binary frame: (keyframe, access unit)."""
    b0, b1 = recv_exact(sock, 2)
    assert b0 == 0x82, f"not a final binary frame: {b0:#x}"
    size = b1 & 0x7F
    if size == 126:
        size = struct.unpack(">H", recv_exact(sock, 2))[0]
    elif size == 127:
        size = struct.unpack(">Q", recv_exact(sock, 8))[0]
    data = recv_exact(sock, size)
    flags, _ = HEADER.unpack_from(data)
    return bool(flags & KEYFRAME), data[HEADER.size :]


@pytest.fixture
def served():
    s = Served()
    yield s
    s.close()


def test_a_viewer_that_stops_reading_skips_to_a_keyframe_and_holds_nobody_up(served):
    units = [unit(n, n % 10 == 1, 128 * 1024) for n in range(1, 81)]  # 80 units, 10 MiB
    # a keyframe first, so both viewers start at unit 1
    served.loop.call_soon_threadsafe(served.page.video.put, "top", units[0], 0)
    slow, fast = ws_connect(served.port, 4096), ws_connect(served.port)
    try:
        assert ws_message(fast) == (True, units[0])
        for data in units[1:]:  # the fast viewer takes every unit as it comes
            served.loop.call_soon_threadsafe(served.page.video.put, "top", data, 0)
            assert ws_message(fast)[1] == data
        got = []
        while not got or got[-1][1] != units[-1]:  # the slow one, reading at last
            got.append(ws_message(slow))
        numbers = [units.index(d) + 1 for _, d in got]
        assert len(numbers) < len(units), "the slow viewer was sent every unit"
        assert numbers == sorted(numbers)
        for i in range(1, len(numbers)):
            if numbers[i] != numbers[i - 1] + 1:
                assert got[i][0], f"after unit {numbers[i - 1]} it skipped to P-frame {numbers[i]}"
    finally:
        slow.close()
        fast.close()


def test_the_video_websocket_refuses_another_origin_and_plain_requests(served):
    p = served.port
    status, body = raw(p, request(p, "GET /camera/top.h264 HTTP/1.1"))
    assert status == 400 and b"is a WebSocket" in body
    with pytest.raises(AssertionError, match="403"):
        ws_connect(p, origin="http://evil.example")
    ws_connect(p, origin=f"http://127.0.0.1:{p}").close()
