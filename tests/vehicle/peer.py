"""A scripted MAVLink peer on a real socket, for link-level tests of the vehicle service.

It is not an autopilot: it sends what the test says (HEARTBEATs, garbage, ACKs) and records
every frame the service sends. Flight behaviour is tested against sim.vehicle.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.link import Codec
from shared.runtime.launchfile import free_port


class UdpPeer:
    """Binds 127.0.0.1:port (the service connects with ``udpout:``) and answers the sender."""

    def __init__(self) -> None:
        self.port = free_port()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.settimeout(0.05)
        self.codec_tx, self.codec_rx = Codec(1, 1), Codec(1, 1)
        self.received: list[tuple[float, Any]] = []
        self.peer: tuple[str, int] | None = None
        self.heartbeat: tuple[bool, int, int] | None = None  # armed, mode, system_status
        self.answer_acks = False
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def endpoint(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
                self.peer = addr
                now = time.monotonic()
                for msg in self.codec_rx.decode(data):
                    with self._lock:
                        self.received.append((now, msg))
                    if self.answer_acks and msg.get_type() == "COMMAND_LONG":
                        self.send(
                            mavlink.MAVLink_command_ack_message(msg.command, 0, 0, 0, 255, 190)
                        )
            except TimeoutError:
                pass
            if self.heartbeat is not None and time.monotonic() >= next_hb:
                next_hb = time.monotonic() + 1.0
                armed, mode, status = self.heartbeat
                base = 81 | (128 if armed else 0)
                self.send(mavlink.MAVLink_heartbeat_message(12, 3, base, mode, status, 3))

    def send(self, msg: Any) -> None:
        self.send_bytes(self.codec_tx.encode(msg))

    def send_bytes(self, data: bytes) -> None:
        if self.peer is not None:
            self.sock.sendto(data, self.peer)

    def frames(self, name: str, since: float = 0.0) -> list[Any]:
        with self._lock:
            return [m for t, m in self.received if m.get_type() == name and t >= since]

    def names(self, since: float = 0.0) -> set[str]:
        with self._lock:
            return {m.get_type() for t, m in self.received if t >= since}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()
