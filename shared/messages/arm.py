"""Messages of the arm domain: the manipulator's commands and state on the bus, and the binary
serial protocol of the pneumatic driver (docs/pneumatic-protocol.md, docs/manipulator.md).

The serial protocol lives here because both sides speak it: the manipulator service (host) and
the simulated driver (``sim.pneumatic``, the firmware's twin); ``shared`` is the one place both
may import. It is pure (bytes in, bytes out) and imports no transport.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__ = [
    "ArmCommandReply",
    "ArmGoto",
    "ArmGripper",
    "ArmState",
    "ArmStop",
    "ArmTrajectory",
    "ArmVent",
]

# --- bus messages -----------------------------------------------------------------------------
Point3 = Annotated[
    list[float],
    msgspec.Meta(min_length=3, max_length=3, description="x, y, z in m, arm_mount frame"),
]
Speed = Annotated[
    float, msgspec.Meta(ge=0.0, le=1.0, description="tip speed in m/s; 0: the service default")
]
# vented: every channel 0 kPa; moving: following a motion; settling: the motion's end commanded,
# pressures not yet there; at_target: arrived and holding; holding: stopped (stop, stale depth)
Motion = Literal["moving", "settling", "at_target", "holding", "vented"]
GripperState = Literal["open", "opening", "closing", "closed"]
LinkState = Literal["disconnected", "handshaking", "connected"]


class ArmGoto(Message, forbid_unknown_fields=True):
    """``manipulator/cmd/goto``: move the tip to ``point_m`` (arm_mount frame) along a straight
    line (through chamber-length space when the line leaves the workspace).

    ``wait=False``: the reply comes once the motion is accepted and started; follow it with
    ``manipulator/state`` (``command_id``, ``motion`` = ``moving`` ... ``at_target``).
    ``wait=True``: the reply comes on arrival (pressures settled), or an error reply if the motion
    is aborted (stop, vent, depth stale, link lost); give the request a long enough timeout.
    """

    point_m: Point3
    speed_m_s: Speed = 0.0
    wait: bool = False


class ArmTrajectory(Message, forbid_unknown_fields=True):
    """``manipulator/cmd/trajectory``: follow a path at ``speed_m_s``, cut into points at most
    ``spacing_m`` apart (the paper: 0.5 mm).

    kind ``line``: ``points_m`` = [start, end]; ``arc``: [start, end], a helical arc about the
    vertical axis through ``center_xy_m`` (counter-clockwise seen from above unless
    ``clockwise``); ``polyline``: two or more waypoints. If the tip is not at the start, it first
    moves there (``phase`` ``approach`` in the state), at ``approach_speed_m_s`` (0: the same).
    """

    kind: Literal["line", "arc", "polyline"]
    points_m: Annotated[list[Point3], msgspec.Meta(min_length=2, max_length=2000)]
    speed_m_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]
    spacing_m: Annotated[float, msgspec.Meta(ge=1e-4, le=5e-3)] = 5e-4
    center_xy_m: Annotated[list[float], msgspec.Meta(min_length=2, max_length=2)] = msgspec.field(
        default_factory=lambda: [0.0, 0.0]
    )
    clockwise: bool = False
    approach_speed_m_s: Speed = 0.0
    wait: bool = False


class ArmGripper(Message, forbid_unknown_fields=True):
    """``manipulator/cmd/gripper``: open or close the soft gripper (its channel's pressure closes
    it). ``wait=True`` replies once the gripper pressure has settled."""

    action: Literal["open", "close"]
    wait: bool = False


class ArmStop(Message, forbid_unknown_fields=True):
    """``manipulator/cmd/stop``: abort the motion and hold the current setpoints."""

    reason: str = ""


class ArmVent(Message, forbid_unknown_fields=True):
    """``manipulator/cmd/vent``: every channel to 0 kPa (the safe state; always accepted)."""

    reason: str = ""


class ArmCommandReply(Message):
    """The positive answer to a manipulator command (refusals are error replies with a reason)."""

    command_id: int = 0
    detail: str = ""
    motion: Motion = "vented"
    points: int = 0  # planned points of a goto/trajectory
    duration_s: float = 0.0  # planned duration of the motion (s, service clock)


class ArmState(Message):
    """``manipulator/state`` (>= 20 Hz): what the manipulator commands, measures and refuses.

    Pressures are gauge (above atmosphere) as the driver delivers them, except
    ``differential_pa`` (inside minus the water outside: what the calibration maps to length).
    ``setpoints_pa``/``measured_pa`` hold all 10 driver channels (channel i at index i).
    """

    motion: Motion = "vented"
    command_id: int = 0  # the current or last motion command (0: none yet)
    phase: Literal["", "approach", "path"] = ""
    progress: float = 0.0  # 0..1 along the current motion
    target_m: list[float] = []  # final target of the current/last motion
    setpoint_m: list[float] = []  # the point being commanded now (model)
    tip_estimate_m: list[float] = []  # model tip from the measured pressures
    backbone_m: list[list[float]] = []  # model backbone from the measured pressures
    differential_pa: list[float] = []  # commanded p0: bending 1-3, elongation, gripper
    setpoints_pa: list[float] = []  # the 10 channels as sent (gauge)
    measured_pa: list[float] = []  # the 10 channels as the driver measures them (gauge)
    gripper: GripperState = "open"
    gripper_command_id: int = 0
    faults: list[str] = []
    link: LinkState = "disconnected"
    driver: str = ""  # port and firmware version once connected
    driver_status: list[str] = []  # the driver's status and fault flags
    depth_m: float = 0.0  # the arm tip's depth used for compensation (m, positive down)
    depth_age_s: float = -1.0  # age of that depth (-1: never received)
    motion_allowed: bool = False
    refuse_reason: str = ""  # why new motion is refused now ("" when allowed)


# --- the serial protocol of the pneumatic driver ----------------------------------------------
# Frame: START, LEN, TYPE, SEQ, PAYLOAD[LEN], CRC16 (little-endian) over LEN..PAYLOAD;
# CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF). Multi-byte fields are little-endian.
PROTOCOL_VERSION = (1, 0)
START = 0xA5
MAX_PAYLOAD = 64
HEADER = 4  # START, LEN, TYPE, SEQ
OVERHEAD = HEADER + 2
CHANNELS = 10
PRESSURE_LSB_PA = 10.0  # one count of a pressure field
MAX_COUNTS = 50_000  # 500 kPa


def arm_channels_problem(channels: list) -> str | None:
    """Why ``channels`` is not 4 distinct driver channels 0..9 (bending 1-3, elongation), or None."""
    if len(channels) != 4 or len(set(channels)) != 4:
        return f"expected 4 distinct driver channels, got {channels}"
    if not all(isinstance(c, int) and 0 <= c < CHANNELS for c in channels):
        return f"driver channels are 0..{CHANNELS - 1}, got {channels}"
    return None


class MsgType(IntEnum):
    HELLO = 0x01  # host: u8 major, u8 minor
    SETPOINTS = 0x02  # host: N x u16 (N = 1..10; channels >= N are set to 0)
    VENT = 0x03  # host: empty
    HELLO_ACK = 0x81  # driver: see HelloAck
    READBACK = 0x82  # driver: see Readback
    NAK = 0x83  # driver: u8 seq, u8 type, u8 reason
    STATS = 0x84  # driver: see DriverStats


class Status(IntFlag):
    ARMED = 0x0001  # handshake done: SETPOINTS are accepted
    VENTED = 0x0002  # every channel commanded to 0 (power-on, VENT, watchdog)
    WATCHDOG = 0x0004  # the watchdog vented (latched until the next HELLO)
    SATURATED = 0x0008  # a valve is at its limit and cannot reach its setpoint


class Fault(IntFlag):
    SENSOR = 0x0001  # a pressure sensor reads out of range
    SUPPLY_LOW = 0x0002  # supply pressure too low for the setpoints
    OVERPRESSURE = 0x0004  # a channel measured above the maximum: it was vented
    RX_ERRORS = 0x0008  # bad frames were received since the last STATS


class NakReason(IntEnum):
    UNKNOWN_TYPE = 1
    BAD_PAYLOAD = 2
    NOT_ARMED = 3
    VERSION = 4
    OUT_OF_RANGE = 5


class ProtocolError(ValueError):
    """A payload that does not decode (the message says which field is wrong)."""


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE (check value of b"123456789": 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((len(payload), int(msg_type), seq & 0xFF)) + payload
    return bytes((START,)) + body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes


@dataclass
class FrameParser:
    """Byte stream -> valid frames. Resynchronises after garbage, bad lengths, bad CRCs and
    truncated frames: a frame that fails its CRC is dropped from its start byte and the parser
    rescans from the next byte; an incomplete frame is dropped as soon as a complete valid frame
    starts after its start byte (so a corrupted LEN cannot hold later frames back). Every
    rejection is counted; no rejected byte is ever returned in a frame."""

    frames_ok: int = 0
    bad_crc: int = 0
    bad_length: int = 0
    garbage_bytes: int = 0
    _buf: bytearray = field(default_factory=bytearray)

    @property
    def rejected(self) -> int:
        return self.bad_crc + self.bad_length

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        out: list[Frame] = []
        while buf:
            if buf[0] != START:
                i = buf.find(START)
                skip = len(buf) if i < 0 else i
                self.garbage_bytes += skip
                del buf[:skip]
                continue
            if len(buf) < 2:
                break
            n = buf[1]
            if n > MAX_PAYLOAD:
                self.bad_length += 1
                del buf[:1]
                continue
            total = n + OVERHEAD
            if len(buf) < total:
                # A corrupted LEN must not hold back a complete frame that follows it.
                later = self._complete_frame_after(buf)
                if later < 0:
                    break
                self.bad_length += 1
                del buf[:later]
                continue
            (crc,) = struct.unpack_from("<H", buf, total - 2)
            if crc != crc16(memoryview(buf)[1 : total - 2]):
                self.bad_crc += 1
                del buf[:1]
                continue
            out.append(Frame(buf[2], buf[3], bytes(buf[HEADER : HEADER + n])))
            self.frames_ok += 1
            del buf[:total]
        return out

    @staticmethod
    def _complete_frame_after(buf: bytearray) -> int:
        """Index of the first later start byte that begins a complete, valid frame, or -1."""
        i = buf.find(START, 1)
        while i >= 0:
            if i + 2 <= len(buf) and buf[i + 1] <= MAX_PAYLOAD:
                end = i + buf[i + 1] + OVERHEAD
                if end <= len(buf):
                    (crc,) = struct.unpack_from("<H", buf, end - 2)
                    if crc == crc16(memoryview(buf)[i + 1 : end - 2]):
                        return i
            i = buf.find(START, i + 1)
        return -1


def _counts(pressures_pa) -> list[int]:
    return [int(round(float(p) / PRESSURE_LSB_PA)) for p in pressures_pa]


def encode_hello(version: tuple[int, int] = PROTOCOL_VERSION) -> bytes:
    return struct.pack("<BB", *version)


def decode_hello(payload: bytes) -> tuple[int, int]:
    if len(payload) != 2:
        raise ProtocolError(f"HELLO payload must be 2 bytes, got {len(payload)}")
    return payload[0], payload[1]


def encode_setpoints(pressures_pa) -> bytes:
    """SETPOINTS payload for 1..10 channels (Pa, gauge); values must be in 0..500 kPa."""
    counts = _counts(pressures_pa)
    if not 1 <= len(counts) <= CHANNELS:
        raise ProtocolError(f"SETPOINTS carries 1..{CHANNELS} channels, got {len(counts)}")
    for i, c in enumerate(counts):
        if not 0 <= c <= MAX_COUNTS:
            raise ProtocolError(
                f"channel {i} setpoint {c * PRESSURE_LSB_PA / 1e3:.2f} kPa outside 0..500 kPa"
            )
    return struct.pack(f"<{len(counts)}H", *counts)


def decode_setpoints(payload: bytes) -> list[float]:
    """The 10 channel setpoints (Pa); raises ProtocolError (with the NAK reason in ``args[1]``)."""
    n = len(payload)
    if n == 0 or n % 2 or n > 2 * CHANNELS:
        raise ProtocolError(f"SETPOINTS payload of {n} bytes", NakReason.BAD_PAYLOAD)
    counts = struct.unpack(f"<{n // 2}H", payload)
    if max(counts) > MAX_COUNTS:
        i = counts.index(max(counts))
        raise ProtocolError(
            f"channel {i} setpoint {counts[i] * PRESSURE_LSB_PA / 1e3:.2f} kPa > 500 kPa",
            NakReason.OUT_OF_RANGE,
        )
    out = [c * PRESSURE_LSB_PA for c in counts]
    return out + [0.0] * (CHANNELS - len(out))


@dataclass(frozen=True)
class HelloAck:
    protocol: tuple[int, int]
    firmware: tuple[int, int, int]
    channels: int = CHANNELS
    max_pressure_pa: float = MAX_COUNTS * PRESSURE_LSB_PA
    watchdog_ms: int = 500
    readback_hz: int = 100
    _FMT = "<BBBBBBHHB"

    def encode(self) -> bytes:
        return struct.pack(
            self._FMT, *self.protocol, *self.firmware, self.channels,
            int(round(self.max_pressure_pa / PRESSURE_LSB_PA)), self.watchdog_ms, self.readback_hz,
        )  # fmt: skip

    @classmethod
    def decode(cls, payload: bytes) -> HelloAck:
        if len(payload) != struct.calcsize(cls._FMT):
            raise ProtocolError(f"HELLO_ACK payload must be 11 bytes, got {len(payload)}")
        a, b, fa, fb, fc, ch, mx, wd, hz = struct.unpack(cls._FMT, payload)
        return cls((a, b), (fa, fb, fc), ch, mx * PRESSURE_LSB_PA, wd, hz)


@dataclass(frozen=True)
class Readback:
    status: int
    faults: int
    ack_seq: int  # SEQ of the last valid host frame
    pressures_pa: tuple[float, ...]  # measured, one per channel

    def encode(self) -> bytes:
        counts = [min(max(c, 0), 0xFFFF) for c in _counts(self.pressures_pa)]
        return struct.pack(f"<HHB{len(counts)}H", self.status, self.faults, self.ack_seq, *counts)

    @classmethod
    def decode(cls, payload: bytes) -> Readback:
        n = len(payload) - 5
        if n < 2 or n % 2 or n > 2 * CHANNELS:
            raise ProtocolError(f"READBACK payload of {len(payload)} bytes")
        status, faults, ack = struct.unpack_from("<HHB", payload)
        counts = struct.unpack_from(f"<{n // 2}H", payload, 5)
        return cls(status, faults, ack, tuple(c * PRESSURE_LSB_PA for c in counts))


@dataclass(frozen=True)
class Nak:
    seq: int
    type: int
    reason: int

    def encode(self) -> bytes:
        return struct.pack("<BBB", self.seq, self.type, self.reason)

    @classmethod
    def decode(cls, payload: bytes) -> Nak:
        if len(payload) != 3:
            raise ProtocolError(f"NAK payload must be 3 bytes, got {len(payload)}")
        return cls(*payload)


@dataclass(frozen=True)
class DriverStats:
    uptime_ms: int
    rx_ok: int
    rx_bad_crc: int
    rx_bad_length: int
    rx_refused: int  # valid frames answered with a NAK
    watchdog_trips: int
    _FMT = "<IIHHHH"

    def encode(self) -> bytes:
        vals = (self.uptime_ms & 0xFFFFFFFF, self.rx_ok & 0xFFFFFFFF) + tuple(
            v & 0xFFFF for v in (self.rx_bad_crc, self.rx_bad_length, self.rx_refused,
                                 self.watchdog_trips)
        )  # fmt: skip
        return struct.pack(self._FMT, *vals)

    @classmethod
    def decode(cls, payload: bytes) -> DriverStats:
        if len(payload) != struct.calcsize(cls._FMT):
            raise ProtocolError(f"STATS payload must be 16 bytes, got {len(payload)}")
        return cls(*struct.unpack(cls._FMT, payload))


def flag_names(status: int, faults: int) -> list[str]:
    """Readable names of the set status and fault bits, e.g. ``["ARMED", "fault:SENSOR"]``."""
    names = [f.name for f in Status if status & f and f.name]
    return names + [f"fault:{f.name}" for f in Fault if faults & f and f.name]
