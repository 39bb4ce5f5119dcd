"""The autopilot link: endpoint strings, non-blocking transports, and pymavlink's codec.

Endpoints (as pymavlink/MAVProxy spell them):
    udpin:HOST:PORT    listen; answer whoever sent last (ArduSub SITL sends to 14550)
    udpout:HOST:PORT   send there; read the answers on our own port
    tcp:HOST:PORT      connect (ArduSub SITL listens on 5760); reconnects when dropped
    tcpin:HOST:PORT    listen for one TCP client
    serial:DEVICE[:BAUD] or /dev/...   a serial port (pyserial), BAUD from config if absent

The transports never block the event loop: ``open`` may (run it in a thread), ``read`` and
``write`` do not. ``Codec`` wraps pymavlink's MAVLink 2 parser: bad bytes are counted, never
raised.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from shared.security.mavlink_signing import enable_signing, is_rejected

KINDS = ("udpin", "udpout", "tcp", "tcpin", "serial")
READ_SIZE = 65536
MAX_PENDING = 65536  # TCP bytes queued for a slow autopilot before frames are dropped


class TransportClosed(ConnectionError):
    """The transport is gone (TCP peer closed, serial unplugged): reopen it."""


@dataclass(frozen=True)
class Endpoint:
    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 115200

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str, baud: int = 115200) -> Endpoint:
    """Parse an endpoint string; ValueError says what is wrong with it."""
    text = text.strip()
    if text.startswith(("/dev/", "serial:")):
        rest = text.removeprefix("serial:")
        device, rate = rest, ""
        for sep in (",", ":"):
            head, found, tail = rest.rpartition(sep)
            if found and head:
                device, rate = head, tail
                break
        if not device:
            raise ValueError(f"bad MAVLink endpoint {text!r}: no serial device")
        if rate and not rate.isdigit():
            raise ValueError(f"bad MAVLink endpoint {text!r}: baud rate {rate!r} is not a number")
        return Endpoint("serial", device=device, baud=int(rate) if rate else baud)
    kind, sep, rest = text.partition(":")
    kind = "udpin" if kind == "udp" else kind
    if not sep or kind not in KINDS:
        raise ValueError(
            f"bad MAVLink endpoint {text!r}: expected udpin:/udpout:/tcp:/tcpin:HOST:PORT "
            "or serial:DEVICE[:BAUD]"
        )
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(
            f"bad MAVLink endpoint {text!r}: expected HOST:PORT with a port in 1..65535"
        )
    return Endpoint(kind, host or "0.0.0.0", int(port))


class Transport:
    """Base: a non-blocking byte pipe with a file descriptor for the event loop."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.sock: Any = None

    def open(self) -> None:  # may block: call it in a thread
        raise NotImplementedError

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> bytes:
        raise NotImplementedError

    def write(self, data: bytes) -> bool:
        raise NotImplementedError

    def close(self) -> None:
        if self.sock is not None:
            try:
                self.sock.close()
            finally:
                self.sock = None

    def shutdown(self) -> None:
        """Close for good (a tcpin server socket too)."""
        self.close()

    @property
    def is_open(self) -> bool:
        return self.sock is not None


class UdpTransport(Transport):
    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__(endpoint)
        self.peer: tuple[str, int] | None = None

    def open(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if self.endpoint.kind == "udpin":
            sock.bind((self.endpoint.host, self.endpoint.port))
        else:
            self.peer = (self.endpoint.host, self.endpoint.port)
        sock.setblocking(False)
        self.sock = sock

    def read(self) -> bytes:
        chunks = []
        while True:
            try:
                data, addr = self.sock.recvfrom(READ_SIZE)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # udpout: nobody listens yet (ICMP); keep trying
                continue
            if self.endpoint.kind == "udpin":
                self.peer = addr
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> bool:
        if self.sock is None or self.peer is None:
            return False
        try:
            self.sock.sendto(data, self.peer)
            return True
        except OSError:  # refused / unreachable: the peer is not there now
            return False


class TcpTransport(Transport):
    def __init__(self, endpoint: Endpoint, connect_timeout_s: float = 2.0) -> None:
        super().__init__(endpoint)
        self.connect_timeout_s = connect_timeout_s
        self._server: socket.socket | None = None
        self._pending = bytearray()  # bytes the kernel did not take yet (frames stay whole)

    def open(self) -> None:
        if self.endpoint.kind == "tcp":
            sock = socket.create_connection(
                (self.endpoint.host, self.endpoint.port), self.connect_timeout_s
            )
        else:  # tcpin: wait for one client
            if self._server is None:
                server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                server.bind((self.endpoint.host, self.endpoint.port))
                server.listen(1)
                server.settimeout(self.connect_timeout_s)
                self._server = server
            sock, _ = self._server.accept()
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self.sock = sock

    def read(self) -> bytes:
        chunks = []
        while True:
            try:
                data = self.sock.recv(READ_SIZE)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                raise TransportClosed(f"{self.endpoint}: {exc}") from None
            if not data:
                raise TransportClosed(f"{self.endpoint}: closed by the autopilot")
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> bool:
        """Queue a whole frame (dropped if the queue is full) and send what the kernel takes."""
        if self.sock is None:
            return False
        self._flush()
        if len(self._pending) + len(data) > MAX_PENDING:
            return False  # the autopilot is not reading: drop this frame, the stream goes on
        self._pending += data
        self._flush()
        return True

    def _flush(self) -> None:
        while self._pending:
            try:
                sent = self.sock.send(self._pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # reset / broken pipe: the reader will see the close
                self._pending.clear()
                return
            del self._pending[:sent]

    def close(self) -> None:
        self._pending.clear()
        super().close()

    def shutdown(self) -> None:
        self.close()
        if self._server is not None:
            self._server.close()
            self._server = None


class SerialTransport(Transport):
    def open(self) -> None:
        import serial  # pyserial, only when a serial link is used

        self.sock = serial.Serial(
            self.endpoint.device, self.endpoint.baud, timeout=0, write_timeout=0
        )

    def read(self) -> bytes:
        try:
            return self.sock.read(self.sock.in_waiting or 1)
        except Exception as exc:  # serial.SerialException: unplugged
            raise TransportClosed(f"{self.endpoint}: {exc}") from None

    def write(self, data: bytes) -> bool:
        try:
            self.sock.write(data)
            return True
        except Exception:  # a write timeout or an unplugged port: the reader will notice
            return False


def make_transport(endpoint: Endpoint) -> Transport:
    if endpoint.kind in ("udpin", "udpout"):
        return UdpTransport(endpoint)
    if endpoint.kind in ("tcp", "tcpin"):
        return TcpTransport(endpoint)
    return SerialTransport(endpoint)


class Codec:
    """MAVLink 2 framing with pymavlink: bytes -> messages, messages -> bytes (our sysid).

    With ``signing_key`` (32 bytes) every frame sent is signed and only signed frames are taken
    (shared/security/mavlink_signing.py); ``rejected`` counts the dropped ones."""

    def __init__(
        self, sysid: int, compid: int, signing_key: bytes | None = None, link_id: int = 0
    ) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True  # bad bytes come back as BAD_DATA, not exceptions
        self.bad = 0
        self.unknown = 0  # well-formed frames of messages this dialect does not know
        self.received = 0
        self.rejected = 0  # unsigned or wrongly signed frames dropped (signing on)
        self.signing = signing_key is not None
        if signing_key is not None:
            enable_signing(self.mav.signing, signing_key, link_id)

    @property
    def bad_signatures(self) -> int:
        """Of ``rejected``: the frames that carried a signature that did not check out."""
        return int(self.mav.signing.badsig_count)

    def decode(self, data: bytes) -> list[Any]:
        """The good messages in ``data`` (partial frames wait for the next call)."""
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed frames even when robust
            self.bad += 1
            self.mav.buf = bytearray()
            self.mav.buf_index = 0
            return []
        good = []
        for msg in msgs:
            kind = msg.get_type()
            if is_rejected(msg):
                self.rejected += 1
            elif kind == "BAD_DATA":
                self.bad += 1
            elif kind == "UNKNOWN" or msg.get_msgId() < 0:
                self.unknown += 1
            else:
                good.append(msg)
        self.received += len(good)
        return good

    def encode(self, msg: Any) -> bytes:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(data)

    def reset(self) -> None:
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
