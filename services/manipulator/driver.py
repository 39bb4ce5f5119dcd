"""Host side of the pneumatic driver protocol (pure: bytes and time in, frames and state out).

Link states: ``disconnected`` (the port is not open), ``handshaking`` (open; HELLO sent every
``hello_period_s`` until a HELLO_ACK of our major version), ``connected`` (the driver is armed
and sends READBACKs). A connected link drops back to handshaking when the driver goes silent
for ``readback_timeout_s`` or reports itself disarmed (its watchdog tripped, or it rebooted):
frames are read in stream order, so any READBACK after the HELLO_ACK reflects the armed driver.

Times are the service clock's (``now_s``, sim time in a simulation). Silence is also measured
on the wall clock when given (``wall_s``) and the link is lost only when the driver was silent
on both: a serial line is a real-time thing, and a sped-up simulation must not turn a 100 ms
scheduling hiccup into a lost driver.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.messages.arm import (
    PROTOCOL_VERSION,
    DriverStats,
    FrameParser,
    HelloAck,
    MsgType,
    Nak,
    NakReason,
    ProtocolError,
    Readback,
    Status,
    encode_frame,
    encode_hello,
    encode_setpoints,
    flag_names,
)


@dataclass
class DriverSession:
    hello_period_s: float = 0.2
    readback_timeout_s: float = 0.3
    state: str = "disconnected"
    hello: HelloAck | None = None
    readback: Readback | None = None
    readback_at_s: float = 0.0
    readback_wall_s: float | None = None
    stats: DriverStats | None = None
    fault: str = ""  # the last link problem, for the arm state
    parser: FrameParser = field(default_factory=FrameParser)
    naks: int = 0
    decode_errors: int = 0
    readbacks: int = 0
    _seq: int = 0
    _next_hello_s: float = 0.0

    @property
    def connected(self) -> bool:
        return self.state == "connected"

    def opened(self, now_s: float, wall_s: float | None = None) -> None:
        self.state = "handshaking"
        self.parser = FrameParser()
        self.readback = None
        self.readback_at_s, self.readback_wall_s = now_s, wall_s
        self._next_hello_s = now_s

    def closed(self, reason: str) -> None:
        self.state = "disconnected"
        self.fault = reason
        self.readback = None

    def _frame(self, kind: MsgType, payload: bytes = b"") -> bytes:
        self._seq = (self._seq + 1) & 0xFF
        return encode_frame(kind, self._seq, payload)

    def setpoints(self, pressures_pa) -> bytes:
        return self._frame(MsgType.SETPOINTS, encode_setpoints(pressures_pa))

    def vent(self) -> bytes:
        return self._frame(MsgType.VENT)

    def silent_s(self, now_s: float, wall_s: float | None = None) -> float:
        """How long the driver has been silent (the shorter of service and wall time)."""
        quiet = now_s - self.readback_at_s
        if wall_s is not None and self.readback_wall_s is not None:
            quiet = min(quiet, wall_s - self.readback_wall_s)
        return quiet

    def poll(self, now_s: float, wall_s: float | None = None) -> list[bytes]:
        """Frames the link needs now (HELLOs) and the readback timeout."""
        if self.state == "disconnected":
            return []
        quiet = self.silent_s(now_s, wall_s)
        if self.state == "connected" and quiet > self.readback_timeout_s:
            self._rehandshake(now_s, f"driver silent for {quiet:.2f} s")
        if self.state == "handshaking" and now_s >= self._next_hello_s:
            self._next_hello_s = now_s + self.hello_period_s
            return [self._frame(MsgType.HELLO, encode_hello())]
        return []

    def _rehandshake(self, now_s: float, reason: str) -> None:
        self.state = "handshaking"
        self.fault = reason
        self._next_hello_s = now_s

    def receive(self, data: bytes, now_s: float, wall_s: float | None = None) -> None:
        for frame in self.parser.feed(data):
            try:
                self._handle(frame.type, frame.payload, now_s, wall_s)
            except ProtocolError as exc:
                self.decode_errors += 1
                self.fault = f"bad frame from the driver: {exc}"

    def _handle(self, kind: int, payload: bytes, now_s: float, wall_s: float | None) -> None:
        if kind == MsgType.READBACK:
            rb = Readback.decode(payload)
            self.readback, self.readback_at_s, self.readback_wall_s = rb, now_s, wall_s
            self.readbacks += 1
            if self.state == "connected" and not rb.status & Status.ARMED:
                why = "watchdog tripped" if rb.status & Status.WATCHDOG else "driver disarmed"
                self._rehandshake(now_s, f"{why}: handshaking again")
        elif kind == MsgType.HELLO_ACK:
            ack = HelloAck.decode(payload)
            if ack.protocol[0] != PROTOCOL_VERSION[0]:
                theirs, ours = f"{ack.protocol[0]}.{ack.protocol[1]}", f"{PROTOCOL_VERSION[0]}.x"
                self.fault = f"driver speaks protocol {theirs}, we {ours}"
                return
            if self.state == "handshaking":
                self.hello, self.state, self.fault = ack, "connected", ""
                self.readback_at_s, self.readback_wall_s = now_s, wall_s
        elif kind == MsgType.NAK:
            nak = Nak.decode(payload)
            self.naks += 1
            known = {r.value: r.name for r in NakReason}
            reason = known.get(nak.reason, f"reason {nak.reason}")
            self.fault = f"driver refused a frame (type 0x{nak.type:02x}): {reason}"
            if nak.reason == NakReason.NOT_ARMED and self.state == "connected":
                self._rehandshake(now_s, "driver not armed: handshaking again")
        elif kind == MsgType.STATS:
            self.stats = DriverStats.decode(payload)

    def flags(self) -> list[str]:
        if self.readback is None:
            return []
        return flag_names(self.readback.status, self.readback.faults)

    def describe(self) -> str:
        if self.hello is None:
            return ""
        fw = ".".join(map(str, self.hello.firmware))
        major, minor = self.hello.protocol
        return f"firmware {fw}, protocol {major}.{minor}, {self.hello.channels} channels"
