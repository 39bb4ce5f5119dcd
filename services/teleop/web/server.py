"""The surface page's HTTP server (asyncio, standard library only).

    GET  /                      the page (static/index.html, app.js, style.css)
    GET  /api/state             the HUD snapshot (JSON)
    GET  /api/events            the HUD as Server-Sent Events, at most ``sse_hz``
    GET  /camera/<name>.mjpg    live frames as multipart/x-mixed-replace (an <img> plays it)
    GET  /camera/<name>.jpg     the newest frame
    POST /api/<action>          page controls (lease take/release, camera); needs the header
                                ``X-Seapick: 1`` (a cross-site page cannot send it without a
                                CORS preflight, which this server never grants)

Every request must name this server in ``Host`` (no DNS rebinding). Each video client gets
the newest frame when it is ready for one: a slow client skips frames, never holds others up.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

log = logging.getLogger("seapick.teleop.web")

STATIC = Path(__file__).with_name("static")
_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
_MAX_HEADER = 16 * 1024
_MAX_BODY = 16 * 1024
_BOUNDARY = "seapickframe"
_REASONS = {
    200: "OK",
    400: "Bad Request",
    403: "Forbidden",
    404: "Not Found",
    405: "Method Not Allowed",
    409: "Conflict",
    413: "Payload Too Large",
    503: "Service Unavailable",
}

Action = Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]


class HttpError(Exception):
    def __init__(self, status: int, reason: str) -> None:
        super().__init__(reason)
        self.status, self.reason = status, reason


@dataclass
class Frame:
    data: bytes
    format: str  # jpeg, png, webp, avif
    n: int = 0  # the hub's count: tells a new frame from the one a client has


class FrameHub:
    """The newest frame of each camera, and a wake-up for the clients waiting on it."""

    def __init__(self) -> None:
        self.frames: dict[str, Frame] = {}
        self._events: dict[str, asyncio.Event] = {}
        self._n = 0

    def _event(self, camera: str) -> asyncio.Event:
        return self._events.setdefault(camera, asyncio.Event())

    def put(self, camera: str, data: bytes, format: str) -> None:
        self._n += 1
        self.frames[camera] = Frame(data, format, self._n)
        event = self._event(camera)
        self._events[camera] = asyncio.Event()  # later waiters wait for the next one
        event.set()

    async def next(self, camera: str, after: int) -> Frame:
        while True:
            frame = self.frames.get(camera)
            if frame is not None and frame.n != after:
                return frame
            await self._event(camera).wait()


class PageServer:
    def __init__(
        self,
        snapshot: Callable[[], dict[str, Any]],
        version: Callable[[], int],
        frames: FrameHub,
        actions: dict[str, Action],
        host: str = "127.0.0.1",
        port: int = 8088,
        sse_hz: float = 10.0,
    ) -> None:
        self.snapshot, self.version, self.frames, self.actions = snapshot, version, frames, actions
        self.host, self.port, self.sse_hz = host, port, sse_hz
        self._server: asyncio.AbstractServer | None = None
        self._clients: set[asyncio.Task[Any]] = set()
        self.requests = 0
        self.rejected = 0

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._handle, self.host, self.port)
        self.port = self._server.sockets[0].getsockname()[1]  # port 0: the one picked

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            for task in list(self._clients):
                task.cancel()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)
            self._server = None

    # -- one connection: one request --------------------------------------------------------
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._clients.add(task)
        try:
            method, target, headers, body = await asyncio.wait_for(self._read(reader), 10.0)
            self.requests += 1
            self._check_host(headers)
            await self._route(method, target, headers, body, writer)
        except HttpError as exc:
            self.rejected += 1
            await self._send(
                writer, exc.status, json.dumps({"error": exc.reason}).encode(), "application/json"
            )
        except (TimeoutError, ConnectionError, asyncio.IncompleteReadError):
            pass
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("page request failed")
            with contextlib.suppress(Exception):
                await self._send(writer, 503, b'{"error": "internal error"}', "application/json")
        finally:
            if task is not None:
                self._clients.discard(task)
            writer.close()
            with contextlib.suppress(Exception):
                await writer.wait_closed()

    async def _read(self, reader: asyncio.StreamReader) -> tuple[str, str, dict[str, str], bytes]:
        try:
            head = await reader.readuntil(b"\r\n\r\n")
        except asyncio.LimitOverrunError:
            raise HttpError(413, "request header too large") from None
        if len(head) > _MAX_HEADER:
            raise HttpError(413, "request header too large")
        lines = head.decode("latin-1").split("\r\n")
        parts = lines[0].split(" ")
        if len(parts) != 3 or not parts[2].startswith("HTTP/1."):
            raise HttpError(400, f"bad request line {lines[0][:80]!r}")
        headers: dict[str, str] = {}
        for line in lines[1:]:
            if line:
                name, sep, value = line.partition(":")
                if not sep:
                    raise HttpError(400, f"bad header line {line[:80]!r}")
                headers[name.strip().lower()] = value.strip()
        try:
            length = int(headers.get("content-length", "0"))
        except ValueError:
            raise HttpError(400, "bad Content-Length") from None
        if length < 0 or length > _MAX_BODY:
            raise HttpError(413, f"body of {length} bytes (at most {_MAX_BODY})")
        body = await reader.readexactly(length) if length else b""
        return parts[0], parts[1], headers, body

    def _check_host(self, headers: dict[str, str]) -> None:
        host = headers.get("host", "")
        allowed = {
            f"{self.host}:{self.port}",
            f"[{self.host}]:{self.port}",
            f"localhost:{self.port}",
        }
        if self.host in ("127.0.0.1", "::1", "localhost"):
            allowed |= {f"127.0.0.1:{self.port}", f"[::1]:{self.port}"}
        if self.host in ("0.0.0.0", "::"):
            return  # serving every interface on purpose: any name of this host
        if host not in allowed:
            raise HttpError(403, f"Host {host!r} is not this server")

    async def _route(
        self,
        method: str,
        target: str,
        headers: dict[str, str],
        body: bytes,
        writer: asyncio.StreamWriter,
    ) -> None:
        url = urlsplit(target)
        path = unquote(url.path)
        if method == "POST":
            if headers.get("x-seapick") != "1":
                raise HttpError(403, "page actions need the X-Seapick: 1 header")
            await self._action(path, url.query, body, writer)
            return
        if method not in ("GET", "HEAD"):
            raise HttpError(405, f"{method} is not supported")
        if path in ("/", "/index.html"):
            await self._static("index.html", writer)
        elif path.startswith("/static/"):
            await self._static(path[len("/static/") :], writer)
        elif path == "/api/state":
            await self._send(writer, 200, json.dumps(self.snapshot()).encode(), "application/json")
        elif path == "/api/events":
            await self._events(writer)
        elif path.startswith("/camera/") and path.endswith(".mjpg"):
            await self._mjpeg(path[len("/camera/") : -len(".mjpg")], writer)
        elif path.startswith("/camera/") and path.endswith(".jpg"):
            frame = self.frames.frames.get(path[len("/camera/") : -len(".jpg")])
            if frame is None:
                raise HttpError(404, "no frame from this camera yet")
            await self._send(writer, 200, frame.data, f"image/{frame.format}")
        else:
            raise HttpError(404, f"no page {path}")

    async def _static(self, name: str, writer: asyncio.StreamWriter) -> None:
        path = (STATIC / name).resolve()
        if STATIC.resolve() not in path.parents or path.suffix not in _TYPES or not path.is_file():
            raise HttpError(404, f"no file {name}")
        await self._send(writer, 200, path.read_bytes(), _TYPES[path.suffix])

    async def _action(
        self, path: str, query: str, body: bytes, writer: asyncio.StreamWriter
    ) -> None:
        name = path.removeprefix("/api/")
        action = self.actions.get(name)
        if action is None:
            raise HttpError(404, f"no action {name!r} (have: {', '.join(sorted(self.actions))})")
        args: dict[str, Any] = {k: v[-1] for k, v in parse_qs(query).items()}
        if body:
            try:
                data = json.loads(body)
            except ValueError:
                raise HttpError(400, "the body is not JSON") from None
            if not isinstance(data, dict):
                raise HttpError(400, "the body must be a JSON object")
            args.update(data)
        try:
            result = await action(args)
        except (ValueError, KeyError) as exc:
            raise HttpError(409, str(exc)) from None
        await self._send(writer, 200, json.dumps(result).encode(), "application/json")

    # -- responses ---------------------------------------------------------------------------
    @staticmethod
    async def _send(writer: asyncio.StreamWriter, status: int, body: bytes, ctype: str) -> None:
        head = (
            f"HTTP/1.1 {status} {_REASONS.get(status, 'Error')}\r\nContent-Type: {ctype}\r\n"
            f"Content-Length: {len(body)}\r\nCache-Control: no-store\r\n"
            "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n"
        )
        writer.write(head.encode() + body)
        await writer.drain()

    @staticmethod
    def _stream_head(ctype: str) -> bytes:
        return (
            f"HTTP/1.1 200 OK\r\nContent-Type: {ctype}\r\nCache-Control: no-store\r\n"
            "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n"
        ).encode()

    async def _events(self, writer: asyncio.StreamWriter) -> None:
        writer.write(self._stream_head("text/event-stream"))
        period = 1.0 / self.sse_hz
        sent = -1
        idle = 0.0
        while True:
            version = self.version()
            if version != sent or idle >= 1.0:  # on change, and at 1 Hz anyway (ages move)
                writer.write(b"data: " + json.dumps(self.snapshot()).encode() + b"\n\n")
                await writer.drain()
                sent, idle = version, 0.0
            await asyncio.sleep(period)
            idle += period

    async def _mjpeg(self, camera: str, writer: asyncio.StreamWriter) -> None:
        writer.write(self._stream_head(f"multipart/x-mixed-replace; boundary={_BOUNDARY}"))
        writer.write(f"--{_BOUNDARY}\r\n".encode())
        await writer.drain()
        last = 0
        while True:
            frame = await self.frames.next(camera, last)
            last = frame.n
            # the closing boundary right after the data: the browser shows the frame at once
            writer.write(
                f"Content-Type: image/{frame.format}\r\nContent-Length: {len(frame.data)}\r\n\r\n".encode()
                + frame.data
                + f"\r\n--{_BOUNDARY}\r\n".encode()
            )
            await writer.drain()
