"""Where the simulated autopilot speaks MAVLink: TCP or UDP endpoints on the asyncio loop.

Endpoints use pymavlink's spelling, so the same string works on both sides:

- ``tcpin:HOST:PORT``  listen for TCP clients (ArduSub SITL listens on tcp 5760); each client is
  a peer with its own channel
- ``tcp:HOST:PORT``    connect to a TCP server, reconnecting every second while it is away
- ``udpin:HOST:PORT``  listen for UDP; every source address that writes becomes a peer
- ``udpout:HOST:PORT`` send to a fixed address (SITL and BlueOS send to udp 14550) and take
  the replies that come back to our socket

``Link`` tells its owner about peers through three callbacks: ``on_open(name, send)`` returns
a handle, then ``on_data(handle, bytes)`` and ``on_close(handle)``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

log = logging.getLogger("seapick.sim.vehicle")

KINDS = ("tcpin", "tcp", "udpin", "udpout")
TCP_BUFFER_LIMIT = 256 * 1024  # a client that stops reading loses messages beyond this
MAX_UDP_PEERS = 8
RECONNECT_S = 1.0

OnOpen = Callable[[str, Callable[[bytes], None]], Any]
OnData = Callable[[Any, bytes], None]
OnClose = Callable[[Any], None]


class EndpointError(ValueError):
    pass


@dataclass(frozen=True)
class Endpoint:
    kind: str
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> Endpoint:
        kind, sep, rest = text.partition(":")
        kind = "udpin" if kind == "udp" else kind  # pymavlink's udp: listens
        host, sep2, port = rest.rpartition(":")
        if not sep or not sep2 or kind not in KINDS:
            raise EndpointError(
                f"bad MAVLink endpoint {text!r}: use {', '.join(k + ':HOST:PORT' for k in KINDS)}"
            )
        if not port.isdigit() or not 0 < int(port) < 65536:
            raise EndpointError(f"bad MAVLink endpoint {text!r}: port {port!r} is not 1..65535")
        return cls(kind, host or "127.0.0.1", int(port))

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


class _TcpPeer(asyncio.Protocol):
    def __init__(self, link: Link) -> None:
        self.link = link
        self.transport: asyncio.Transport | None = None
        self.handle: Any = None
        self.closed = asyncio.get_running_loop().create_future()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        if not self.link.accepting:
            transport.close()
            return
        peer = transport.get_extra_info("peername")
        self.handle = self.link.on_open(f"tcp {peer[0]}:{peer[1]}" if peer else "tcp", self.send)
        self.link.tcp_peers.add(self)

    def send(self, data: bytes) -> None:
        t = self.transport
        if t is None or t.is_closing():
            return
        if t.get_write_buffer_size() > TCP_BUFFER_LIMIT:
            self.link.dropped += 1
            return
        t.write(data)

    def data_received(self, data: bytes) -> None:
        if self.handle is not None:
            self.link.on_data(self.handle, data)

    def connection_lost(self, exc: Exception | None) -> None:
        self.link.tcp_peers.discard(self)
        if self.handle is not None:
            self.link.on_close(self.handle)
            self.handle = None
        if not self.closed.done():
            self.closed.set_result(None)


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, link: Link, remote: tuple[str, int] | None) -> None:
        self.link = link
        self.remote = remote  # udpout: the fixed peer
        self.transport: asyncio.DatagramTransport | None = None
        self.peers: dict[tuple[str, int], Any] = {}

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        if self.remote is not None:
            self._peer(self.remote)

    def _peer(self, addr: tuple[str, int]) -> Any:
        handle = self.peers.get(addr)
        if handle is None:
            if len(self.peers) >= MAX_UDP_PEERS:  # forget the oldest
                old = next(iter(self.peers))
                self.link.on_close(self.peers.pop(old))
            handle = self.link.on_open(
                f"udp {addr[0]}:{addr[1]}", lambda data: self._send(data, addr)
            )
            self.peers[addr] = handle
        return handle

    def _send(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.sendto(data, addr)

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        handle = self.peers.get(self.remote) if self.remote is not None else self._peer(addr[:2])
        if handle is not None:
            self.link.on_data(handle, data)

    def error_received(
        self, exc: Exception
    ) -> None:  # e.g. ICMP port unreachable: nobody listens yet
        log.debug("udp: %s", exc)


class Link:
    """One MAVLink endpoint and its peers."""

    def __init__(
        self, endpoint: Endpoint, on_open: OnOpen, on_data: OnData, on_close: OnClose
    ) -> None:
        self.endpoint = endpoint
        self.on_open, self.on_data, self.on_close = on_open, on_data, on_close
        self.accepting = True  # False while the autopilot reboots: TCP clients are turned away
        self.tcp_peers: set[_TcpPeer] = set()
        self.dropped = 0
        self._server: asyncio.base_events.Server | None = None
        self._udp: _Udp | None = None
        self._task: asyncio.Task[None] | None = None
        self._relisten: asyncio.Future[None] | None = None

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        e = self.endpoint
        try:
            if e.kind == "tcpin":
                self._server = await loop.create_server(
                    lambda: _TcpPeer(self), e.host, e.port, reuse_address=True
                )
            elif e.kind == "tcp":
                self._task = asyncio.create_task(self._connect_forever())
            else:
                remote = (e.host, e.port) if e.kind == "udpout" else None
                local = (e.host, e.port) if remote is None else ("0.0.0.0", 0)
                _, proto = await loop.create_datagram_endpoint(
                    lambda: _Udp(self, remote), local_addr=local, remote_addr=None
                )
                self._udp = proto
        except OSError as exc:
            raise EndpointError(
                f"cannot open MAVLink endpoint {e}: {exc.strerror or exc}"
            ) from None

    async def _connect_forever(self) -> None:
        loop = asyncio.get_running_loop()
        e = self.endpoint
        while True:
            try:
                _, peer = await loop.create_connection(lambda: _TcpPeer(self), e.host, e.port)
                await peer.closed
            except OSError:
                pass
            await asyncio.sleep(RECONNECT_S)

    def drop_clients(self) -> None:
        """Close every TCP connection (a restarting autopilot drops its sockets)."""
        for peer in list(self.tcp_peers):
            if peer.transport is not None:
                peer.transport.close()

    def go_offline(self) -> None:
        """As a process that died: TCP clients are dropped and (tcpin) connections refused."""
        self.accepting = False
        self.drop_clients()
        if self._server is not None:
            self._server.close()
            self._server = None

    def go_online(self) -> None:
        """Accept and listen again (tcpin listens anew in the background)."""
        self.accepting = True
        if self.endpoint.kind == "tcpin" and self._server is None and self._relisten is None:
            self._relisten = asyncio.ensure_future(self._listen_again())

    async def _listen_again(self) -> None:
        e = self.endpoint
        try:
            while self._server is None and self.accepting:
                try:
                    self._server = await asyncio.get_running_loop().create_server(
                        lambda: _TcpPeer(self), e.host, e.port, reuse_address=True
                    )
                except OSError as exc:
                    log.warning("cannot listen on %s again yet: %s", e, exc)
                    await asyncio.sleep(RECONNECT_S)
        finally:
            self._relisten = None

    @property
    def peer_count(self) -> int:
        return len(self.tcp_peers) + (len(self._udp.peers) if self._udp else 0)

    async def close(self) -> None:
        self.accepting = False
        if self._relisten is not None:
            self._relisten.cancel()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        self.drop_clients()
        if self._server is not None:
            self._server.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)
        if self._udp is not None and self._udp.transport is not None:
            self._udp.transport.close()
