"""The surface page's HTTP server (aiohttp).

    GET  /                      the page (static/index.html, app.js, style.css)
    GET  /api/state             the HUD snapshot (JSON)
    GET  /api/events            the HUD as Server-Sent Events, at most ``sse_hz``
    GET  /camera/<name>.mjpg    live frames as multipart/x-mixed-replace (an <img> plays it)
    GET  /camera/<name>.jpg     the newest frame
    GET  /camera/<name>.h264    WebSocket: the camera's H.264 access units as binary messages
                                (``video.py``: every unit in order; a slow viewer skips to the
                                next keyframe), for the page's WebCodecs decoder
    POST /api/<action>          page controls (lease take/release, camera); needs the header
                                ``X-Seapick: 1`` (a cross-site page cannot send it without a
                                CORS preflight, which this server never grants)

Every request must name this server in ``Host`` (no DNS rebinding). Each video client gets
the newest frame when it is ready for one: a slow client skips frames, never holds others up.
aiohttp parses the requests: a malformed one, or one with headers over the limits below, gets
a 400 and the server goes on serving; refusals of this module are JSON ``{"error": reason}``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web
from aiohttp.http_exceptions import HttpProcessingError

from services.teleop.web.video import Cursor, VideoHub

log = logging.getLogger("seapick.teleop.web")

STATIC = Path(__file__).with_name("static")
_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
_MAX_BODY = 16 * 1024
# the request parser's limits: at most 64 header lines of 8 KiB; idle or half-sent for 10 s: closed
_LIMITS = {"max_line_size": 8190, "max_field_size": 8190, "max_headers": 64}
_IDLE_S = 10.0
_BOUNDARY = "seapickframe"
_HEADERS = {"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"}

Action = Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]


class _HttpLog(logging.LoggerAdapter):
    """aiohttp logs each malformed request (answered 400) at ERROR with a traceback: one line."""

    def exception(self, msg: object, *args: object, exc_info: Any = True, **kw: Any) -> None:
        if isinstance(exc_info, HttpProcessingError):
            self.info(
                "refused a malformed request (%s): %s", args[0] if args else "", exc_info.message
            )
        else:
            super().exception(msg, *args, exc_info=exc_info, **kw)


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
        video: VideoHub | None = None,
    ) -> None:
        self.snapshot, self.version, self.frames, self.actions = snapshot, version, frames, actions
        self.video = video if video is not None else VideoHub()
        self.host, self.port, self.sse_hz = host, port, sse_hz
        self._runner: web.AppRunner | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    async def start(self) -> None:
        app = web.Application(middlewares=[self._guard], client_max_size=_MAX_BODY)
        app.on_response_prepare.append(_no_store)
        app.router.add_get("/", self._index)
        app.router.add_get("/index.html", self._index)
        app.router.add_get("/static/{name:.+}", self._static)
        app.router.add_get("/api/state", self._state)
        app.router.add_get("/api/events", self._events, allow_head=False)
        app.router.add_get("/camera/{camera}.mjpg", self._mjpeg, allow_head=False)
        app.router.add_get("/camera/{camera}.jpg", self._jpeg)
        app.router.add_get("/camera/{camera}.h264", self._h264, allow_head=False)
        app.router.add_post("/api/{action:.+}", self._action)
        runner = web.AppRunner(
            app,
            access_log=None,
            logger=_HttpLog(log),
            shutdown_timeout=1.0,
            keepalive_timeout=_IDLE_S,
            **_LIMITS,
        )
        await runner.setup()
        try:
            await web.TCPSite(runner, self.host, self.port).start()
        except BaseException:
            await runner.cleanup()
            raise
        self._runner = runner
        self.port = runner.addresses[0][1]  # port 0: the one picked

    async def close(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()  # open streams are cancelled after shutdown_timeout
            self._runner = None

    # -- every request: Host, CSRF header, methods; refusals as JSON ------------------------
    @web.middleware
    async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
        try:
            self._check_host(request.headers.get("Host", ""))
            if request.method == "POST" and request.headers.get("X-Seapick") != "1":
                raise HttpError(403, "page actions need the X-Seapick: 1 header")
            if request.method not in ("GET", "HEAD", "POST"):
                raise HttpError(405, f"{request.method} is not supported")
            return await handler(request)
        except HttpError as exc:
            return _error(exc.status, exc.reason)
        except web.HTTPException as exc:  # the router's 404/405, the body limit's 413
            if exc.status == 404:
                return _error(404, f"no page {request.path}")
            return _error(exc.status, exc.reason)
        except Exception:
            log.exception("page request failed")
            return _error(503, "internal error")

    def _check_host(self, host: str) -> None:
        if self.host in ("0.0.0.0", "::"):
            return  # serving every interface on purpose: any name of this host
        allowed = {
            f"{self.host}:{self.port}",
            f"[{self.host}]:{self.port}",
            f"localhost:{self.port}",
        }
        if self.host in ("127.0.0.1", "::1", "localhost"):
            allowed |= {f"127.0.0.1:{self.port}", f"[::1]:{self.port}"}
        if host not in allowed:
            raise HttpError(403, f"Host {host!r} is not this server")

    # -- pages and snapshots -----------------------------------------------------------------
    async def _index(self, request: web.Request) -> web.Response:
        return _file("index.html")

    async def _static(self, request: web.Request) -> web.Response:
        return _file(request.match_info["name"])

    async def _state(self, request: web.Request) -> web.Response:
        return web.json_response(self.snapshot())

    async def _jpeg(self, request: web.Request) -> web.Response:
        frame = self.frames.frames.get(request.match_info["camera"])
        if frame is None:
            raise HttpError(404, "no frame from this camera yet")
        return web.Response(body=frame.data, content_type=f"image/{frame.format}")

    async def _action(self, request: web.Request) -> web.Response:
        name = request.match_info["action"]
        action = self.actions.get(name)
        if action is None:
            raise HttpError(404, f"no action {name!r} (have: {', '.join(sorted(self.actions))})")
        if (request.content_length or 0) > _MAX_BODY:
            raise HttpError(413, f"body of {request.content_length} bytes (at most {_MAX_BODY})")
        args: dict[str, Any] = dict(request.query)
        body = await request.read()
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
        return web.json_response(result)

    # -- streams: until the client goes ------------------------------------------------------
    async def _events(self, request: web.Request) -> web.StreamResponse:
        return await _stream(request, "text/event-stream", self._snapshots())

    async def _mjpeg(self, request: web.Request) -> web.StreamResponse:
        ctype = f"multipart/x-mixed-replace; boundary={_BOUNDARY}"
        return await _stream(request, ctype, self._parts(request.match_info["camera"]))

    async def _h264(self, request: web.Request) -> web.StreamResponse:
        origin = request.headers.get("Origin")
        if origin is not None and origin.split("://", 1)[-1] != request.headers.get("Host"):
            # a WebSocket has no CORS: a page of another origin could read the video otherwise
            raise HttpError(403, f"Origin {origin!r} is not this server")
        ws = web.WebSocketResponse(max_msg_size=4096)
        if not ws.can_prepare(request).ok:
            raise HttpError(400, "/camera/<name>.h264 is a WebSocket (send Upgrade: websocket)")
        await ws.prepare(request)
        sender = asyncio.create_task(self._units(ws, request.match_info["camera"]))
        try:
            async for msg in ws:  # the page sends nothing; this ends when it goes
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
        return ws

    async def _units(self, ws: web.WebSocketResponse, camera: str) -> None:
        cursor = Cursor()
        with contextlib.suppress(ConnectionError):  # the viewer went
            while not ws.closed:
                unit = await self.video.next(camera, cursor)
                await ws.send_bytes(unit.message())  # waits while the viewer's socket is full

    async def _snapshots(self) -> AsyncIterator[bytes]:
        period = 1.0 / self.sse_hz
        sent = -1
        idle = 0.0
        while True:
            version = self.version()
            if version != sent or idle >= 1.0:  # on change, and at 1 Hz anyway (ages move)
                yield b"data: " + json.dumps(self.snapshot()).encode() + b"\n\n"
                sent, idle = version, 0.0
            await asyncio.sleep(period)
            idle += period

    async def _parts(self, camera: str) -> AsyncIterator[bytes]:
        yield f"--{_BOUNDARY}\r\n".encode()
        last = 0
        while True:
            # the newest frame once this client took the last one: a slow client skips frames
            frame = await self.frames.next(camera, last)
            last = frame.n
            # the closing boundary right after the data: the browser shows the frame at once
            yield (
                f"Content-Type: image/{frame.format}\r\nContent-Length: {len(frame.data)}\r\n\r\n".encode()
                + frame.data
                + f"\r\n--{_BOUNDARY}\r\n".encode()
            )


async def _stream(
    request: web.Request, ctype: str, chunks: AsyncIterator[bytes]
) -> web.StreamResponse:
    """Each chunk once the client took the one before (``write`` waits for a full socket)."""
    response = web.StreamResponse(headers={"Content-Type": ctype})
    await response.prepare(request)
    with contextlib.suppress(ConnectionError):  # the client went
        async for chunk in chunks:
            await response.write(chunk)
    return response


async def _no_store(request: web.Request, response: web.StreamResponse) -> None:
    response.headers.update(_HEADERS)


def _error(status: int, reason: str) -> web.Response:
    return web.json_response({"error": reason}, status=status)


def _file(name: str) -> web.Response:
    path = (STATIC / name).resolve()
    if STATIC.resolve() not in path.parents or path.suffix not in _TYPES or not path.is_file():
        raise HttpError(404, f"no file {name}")
    return web.Response(body=path.read_bytes(), headers={"Content-Type": _TYPES[path.suffix]})
