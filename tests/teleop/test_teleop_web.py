"""The page server (services/teleop/web/server.py) on its own, in this process on a real socket:
malformed and hostile requests get a clean 4xx and the server goes on serving; a viewer that
stops reading skips frames and never holds the others up."""

from __future__ import annotations

import asyncio
import json
import logging
import socket
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from services.teleop.web import server as web_server
from services.teleop.web.server import FrameHub, PageServer


class Served:
    """A PageServer on port 0 with its own event loop in a thread."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.hub = FrameHub()
        self.taken: list[dict[str, Any]] = []
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.page = PageServer(
            lambda: {"cameras": [], "ok": True},
            lambda: 0,
            self.hub,
            {"lease/take": self._take},
            port=0,
        )
        self.call(self.page.start())
        self.port = self.page.port

    async def _take(self, args: dict[str, Any]) -> dict[str, Any]:
        self.taken.append(args)
        return {"detail": "taken"}

    def call(self, coro: Any) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(10)

    def put(self, camera: str, data: bytes) -> None:
        self.loop.call_soon_threadsafe(self.hub.put, camera, data, "jpeg")

    def close(self) -> None:
        self.call(self.page.close())
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)
        self.loop.close()


@pytest.fixture
def served(monkeypatch, caplog) -> Iterator[Served]:
    monkeypatch.setattr(web_server, "_IDLE_S", 1.0)  # a silent connection is dropped after 1 s
    caplog.set_level(logging.DEBUG)
    s = Served()
    yield s
    s.close()
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert not errors, f"the server logged errors: {[r.getMessage() for r in errors]}"


def raw(port: int, data: bytes) -> tuple[int, bytes]:
    """Send bytes as they are; the status of the answer and its body (the server closes)."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(data)
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    head, _, body = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/"), f"not an HTTP answer: {answer[:80]!r}"
    return int(head.split()[1]), body


def request(port: int, line: str, *headers: str, body: bytes = b"") -> bytes:
    host = f"Host: 127.0.0.1:{port}"
    return "\r\n".join([line, host, "Connection: close", *headers, "", ""]).encode() + body


BAD = {
    "garbage": lambda p: b"\x00\x01\x02 garbage \xff\r\n\r\n",
    "no version": lambda p: b"GET /\r\n\r\n",
    "header without colon": lambda p: request(p, "GET / HTTP/1.1", "no colon here"),
    "a 20 KiB header": lambda p: request(p, "GET / HTTP/1.1", "X-Big: " + "a" * 20000),
    "200 headers": lambda p: request(p, "GET / HTTP/1.1", *(f"X-{i}: v" for i in range(200))),
    "a 20 KiB path": lambda p: request(p, "GET /" + "a" * 20000 + " HTTP/1.1"),
    "negative length": lambda p: request(p, "POST /api/lease/take HTTP/1.1", "Content-Length: -1"),
    "length not a number": lambda p: request(
        p, "POST /api/lease/take HTTP/1.1", "X-Seapick: 1", "Content-Length: ten"
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_malformed_request_gets_4xx_and_the_server_goes_on(served, case):
    status, _ = raw(served.port, BAD[case](served.port))
    assert 400 <= status < 500, f"{case}: {status}"
    assert raw(served.port, request(served.port, "GET /api/state HTTP/1.1"))[0] == 200


def test_refusals_name_what_is_wrong(served):
    p = served.port

    def answer(data: bytes) -> tuple[int, str]:
        status, body = raw(p, data)
        return status, json.loads(body)["error"]

    # another name in Host (DNS rebinding), or none
    evil = f"GET /api/state HTTP/1.1\r\nHost: evil.example:{p}\r\nConnection: close\r\n\r\n"
    evil = evil.encode()
    assert answer(evil) == (403, f"Host 'evil.example:{p}' is not this server")
    assert answer(b"GET /api/state HTTP/1.0\r\n\r\n") == (403, "Host '' is not this server")
    # a command without the CSRF header, even with a good body
    post = request(p, "POST /api/lease/take HTTP/1.1", "Content-Length: 2", body=b"{}")
    assert answer(post) == (403, "page actions need the X-Seapick: 1 header")
    assert served.taken == []
    body = b"x" * 20000
    big = request(
        p, "POST /api/lease/take HTTP/1.1", "X-Seapick: 1", f"Content-Length: {len(body)}"
    )
    assert answer(big + body) == (413, "body of 20000 bytes (at most 16384)")
    assert answer(request(p, "PUT /api/state HTTP/1.1")) == (405, "PUT is not supported")
    assert answer(request(p, "GET /nowhere HTTP/1.1")) == (404, "no page /nowhere")
    assert answer(request(p, "GET /static/..%2f..%2fserver.py HTTP/1.1"))[0] == 404
    good = request(p, "POST /api/lease/take?why=x HTTP/1.1", "X-Seapick: 1", "Content-Length: 0")
    assert raw(p, good) == (200, b'{"detail": "taken"}')
    assert served.taken == [{"why": "x"}]


def test_a_silent_or_half_sent_request_is_dropped(served):
    for data in (b"", b"GET / HTTP/1.1\r\nHost: 127"):
        with socket.create_connection(("127.0.0.1", served.port), timeout=10) as sock:
            sock.sendall(data)
            assert sock.recv(100) == b""  # closed by the server (idle 1 s here), no answer
    assert raw(served.port, request(served.port, "GET /api/state HTTP/1.1"))[0] == 200


def _read_parts(sock: socket.socket, buf: bytes, until: bytes) -> tuple[list[bytes], bytes]:
    """MJPEG parts (their bodies) read from the socket until one equals ``until``."""
    parts: list[bytes] = []
    while not parts or parts[-1] != until:
        while True:
            head_end = buf.find(b"\r\n\r\n", buf.find(b"Content-Type: image/"))
            if buf.find(b"Content-Type: image/") >= 0 and head_end >= 0:
                head = buf[:head_end].decode("latin-1")
                length = int(head.rsplit("Content-Length: ", 1)[1])
                if len(buf) >= head_end + 4 + length:
                    parts.append(buf[head_end + 4 : head_end + 4 + length])
                    buf = buf[head_end + 4 + length :]
                    break
            chunk = sock.recv(1 << 20)
            assert chunk, "the stream ended"
            buf += chunk
    return parts, buf


def test_a_viewer_that_stops_reading_skips_frames_and_holds_nobody_up(served):
    def viewer(rcvbuf: int) -> socket.socket:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.settimeout(20)
        sock.connect(("127.0.0.1", served.port))
        sock.sendall(request(served.port, "GET /camera/top.mjpg HTTP/1.1"))
        return sock

    frames = [bytes([n]) * 256 * 1024 for n in range(1, 101)]  # 100 frames, 25 MiB
    slow, fast = viewer(4096), viewer(1 << 20)
    try:
        buf = b""
        for frame in frames:  # the fast viewer takes every frame as it comes
            served.put("top", frame)
            got, buf = _read_parts(fast, buf, frame)
            assert got[-1] == frame
        # the slow one, reading at last, gets what the sockets held, then the newest frame
        parts, _ = _read_parts(slow, b"", frames[-1])
        assert len(parts) < len(frames), "the slow viewer was sent every frame"
        assert parts[-1] == frames[-1]
        assert parts == sorted(parts), "frames out of order"
    finally:
        slow.close()
        fast.close()
