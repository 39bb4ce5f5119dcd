"""Reading an MCAP file record by record, without trusting its end (pure parsing of bytes).

A logger killed mid-write leaves a file with no summary and no footer, possibly cut inside a
record. ``scan`` walks the data section from the start and yields every complete record
(schemas, channels and messages also from inside chunks) and stops at the first record that is
cut or damaged, saying where and why. The last chunk, when cut, is decompressed as far as its
bytes go (zstd and lz4 decompress as a stream), so its complete messages are kept too.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from typing import BinaryIO

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Header, McapRecord, Message, Metadata, Schema

MAGIC = b"\x89MCAP0\r\n"
_INNER = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}


class NotMcap(ValueError):
    """The file does not start with the MCAP magic."""


@dataclass
class ScanEnd:
    """Where the scan stopped: ``complete`` (DataEnd or footer reached) or why not."""

    offset: int = 0  # bytes of the file that were readable records
    complete: bool = False
    reason: str = ""
    partial_messages: int = 0  # messages taken from a cut chunk


def _record(opcode: int, body: bytes) -> McapRecord | None:
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.HEADER:
        return Header.read(stream)
    if opcode == Opcode.METADATA:
        return Metadata.read(stream)
    if opcode == Opcode.ATTACHMENT:
        return _attachment(body)
    return None


def _attachment(body: bytes) -> Attachment:
    record = Attachment.read(ReadDataStream(BytesIO(body)))
    (crc,) = struct.unpack_from("<I", body, len(body) - 4)
    if crc and zlib.crc32(body[:-4]) != crc:
        raise ValueError(f"attachment {record.name!r}: CRC mismatch")
    return record


def inner_records(data: bytes) -> tuple[list[McapRecord], bool]:
    """Records of (possibly cut) uncompressed chunk data; True if the data ended cleanly."""
    out: list[McapRecord] = []
    pos, end = 0, len(data)
    while pos + 9 <= end:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > end:
            return out, False
        if opcode in _INNER:
            try:
                out.append(_record(opcode, data[pos + 9 : pos + 9 + length]))  # type: ignore[arg-type]
            except (ValueError, EndOfFile, struct.error, UnicodeDecodeError):
                return out, False
        pos += 9 + length
    return out, pos == end


def _chunk_header(body: bytes) -> tuple[int, int, str, int, int]:
    """(uncompressed_size, uncompressed_crc, compression, data_offset, data_length)."""
    _start, _end, size, crc = struct.unpack_from("<QQQI", body, 0)
    (clen,) = struct.unpack_from("<I", body, 28)
    compression = body[32 : 32 + clen].decode()
    (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
    return size, crc, compression, 40 + clen, dlen


def decompress(compression: str, data: bytes, size: int, complete: bool) -> bytes:
    """A chunk's records; for a cut chunk, as much as the stream gives."""
    if compression == "":
        return data
    if compression == "zstd":
        if complete:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if compression == "lz4":
        if complete:
            return lz4.frame.decompress(data)
        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def chunk_records(body: bytes, complete: bool) -> tuple[list[McapRecord], str]:
    """The records of a chunk record's body, and "" or why some are missing."""
    try:
        size, crc, compression, offset, dlen = _chunk_header(body)
    except (struct.error, UnicodeDecodeError):
        return [], "chunk header cut"
    data = body[offset : offset + dlen]
    cut = not complete or len(data) < dlen
    try:
        raw = decompress(compression, data, size, not cut)
    except Exception as exc:  # zstd/lz4 errors differ; any of them means the chunk is damaged
        if not cut:
            return [], f"chunk does not decompress: {exc}"
        raw = b""
    if not cut and crc and zlib.crc32(raw) != crc:
        return [], "chunk CRC mismatch"
    records, clean = inner_records(raw)
    return records, "" if clean and not cut else "chunk cut"


def scan(f: BinaryIO, end: ScanEnd | None = None) -> Iterator[McapRecord]:
    """Every complete record, in file order; ``end`` is filled in when the scan stops."""
    end = end if end is not None else ScanEnd()
    if f.read(8) != MAGIC:
        raise NotMcap("not an MCAP file (bad magic)")
    pos = 8
    while True:
        head = f.read(9)
        if len(head) < 9:
            end.offset, end.reason = pos, "file ends without a footer" if not head else "record cut"
            return
        opcode, length = struct.unpack("<BQ", head)
        body = f.read(length) if length < (1 << 36) else b""
        complete = len(body) == length
        if opcode == Opcode.CHUNK:
            records, problem = chunk_records(body, complete)
            if problem and complete:
                end.offset, end.reason = pos, problem
                return
            if not complete:
                end.partial_messages = sum(isinstance(r, Message) for r in records)
            yield from records
            if not complete:
                end.offset, end.reason = pos, "cut inside a chunk"
                return
        elif not complete:
            end.offset, end.reason = pos, f"cut inside a record (opcode {opcode:#x})"
            return
        elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
            end.offset, end.complete, end.reason = pos + 9 + length, True, ""
            return
        else:
            try:
                record = _record(opcode, body)
            except (ValueError, EndOfFile, struct.error, UnicodeDecodeError) as exc:
                end.offset, end.reason = pos, f"damaged record (opcode {opcode:#x}): {exc}"
                return
            if record is not None:
                yield record
        pos += 9 + length
