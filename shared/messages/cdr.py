"""``foxglove.CompressedVideo`` in CDR, the form BlueOS's camera manager publishes on Zenoh
(``video/<name>/stream``, encoding ``application/cdr;foxglove.CompressedVideo``).

The struct is ROS 2's ``foxglove_msgs/msg/CompressedVideo``::

    builtin_interfaces/Time timestamp   # int32 sec, uint32 nanosec
    string frame_id
    uint8[] data
    string format

serialised as plain CDR (XCDR1) little-endian: the 4-byte encapsulation header ``00 01 00
00``, then each field aligned to its size from the end of the header; a string is a uint32
length counting its NUL terminator, the bytes and the NUL; a sequence is a uint32 count and its
elements. Only this one struct: no general CDR codec.
"""

from __future__ import annotations

import struct

from shared.messages.base import Time
from shared.messages.foxglove import CompressedVideo

CDR_LE = b"\x00\x01\x00\x00"
CDR_BE = b"\x00\x00\x00\x00"
ENCODING = "application/cdr;foxglove.CompressedVideo"


class CdrError(ValueError):
    """Bytes that are not a CDR foxglove.CompressedVideo."""


def _pad(n: int) -> bytes:
    return b"\x00" * (-n % 4)


def encode_video(msg: CompressedVideo) -> bytes:
    """CDR (little-endian) bytes of a CompressedVideo (seapick's ``sequence`` is not sent)."""
    out = bytearray(CDR_LE)
    out += struct.pack("<iI", msg.timestamp.sec, msg.timestamp.nsec)
    for i, chunk in enumerate(
        (msg.frame_id.encode() + b"\x00", msg.data, msg.format.encode() + b"\x00")
    ):
        if i:
            out += _pad(len(out) - 4)
        out += struct.pack("<I", len(chunk))
        out += chunk
    return bytes(out)


def decode_video(data: bytes | bytearray | memoryview) -> CompressedVideo:
    """A CompressedVideo from CDR bytes (either byte order); raises CdrError."""
    buf = bytes(data)
    if buf[:4] == CDR_LE:
        order = "<"
    elif buf[:4] == CDR_BE:
        order = ">"
    else:
        raise CdrError(f"not plain CDR: encapsulation header {buf[:4].hex() or 'missing'}")
    pos = 4

    def take(n: int, what: str) -> bytes:
        nonlocal pos
        if pos + n > len(buf):
            raise CdrError(f"truncated CompressedVideo: {what} runs past byte {len(buf)}")
        chunk = buf[pos : pos + n]
        pos += n
        return chunk

    def u32(what: str) -> int:
        nonlocal pos
        pos += -(pos - 4) % 4
        return struct.unpack(order + "I", take(4, what))[0]

    sec, nsec = struct.unpack(order + "iI", take(8, "timestamp"))
    fields = []
    for what in ("frame_id", "data", "format"):
        size = u32(what)
        fields.append(take(size, what))
    frame_id, payload, fmt = fields
    try:
        frame_id_s = frame_id.rstrip(b"\x00").decode()
        fmt_s = fmt.rstrip(b"\x00").decode()
    except UnicodeDecodeError as exc:
        raise CdrError(f"CompressedVideo string is not UTF-8: {exc}") from None
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise CdrError(f"CompressedVideo timestamp {sec} s {nsec} ns is out of range")
    if fmt_s not in ("h264", "h265", "vp9", "av1"):
        raise CdrError(f"CompressedVideo format {fmt_s!r}: not h264, h265, vp9 or av1")
    return CompressedVideo(
        timestamp=Time(sec=sec, nsec=nsec), frame_id=frame_id_s, data=payload, format=fmt_s
    )
