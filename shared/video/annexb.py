"""H.264 bitstreams as Foxglove and browsers want them (pure: bytes in, bytes out).

``foxglove.CompressedVideo`` carries one access unit per message in Annex B form (NAL units
after ``00 00 00 01`` start codes), and every keyframe must carry its SPS and PPS so a viewer
that joins late can start there. Sources differ: RTSP and raw ``.h264`` files are Annex B
already, MP4/MKV hold length-prefixed NAL units with the parameter sets in the ``avcC`` box
(the stream's extradata), and some cameras send SPS/PPS once at the start only.
``ParameterSets`` remembers the newest SPS/PPS and puts them in front of a keyframe that lacks
them; ``to_annexb`` converts length-prefixed units.
"""

from __future__ import annotations

from collections.abc import Iterator

START = b"\x00\x00\x00\x01"
NAL_SLICE, NAL_IDR, NAL_SEI, NAL_SPS, NAL_PPS, NAL_AUD = 1, 5, 6, 7, 8, 9


class BitstreamError(ValueError):
    """Bytes that are not the H.264 they claim to be."""


def nal_units(data: bytes) -> Iterator[bytes]:
    """The NAL units of an Annex B buffer (without their start codes)."""
    n = len(data)
    i = data.find(b"\x00\x00\x01")
    if i < 0:
        if data:
            raise BitstreamError("not Annex B: no start code")
        return
    i += 3
    while i < n:
        j = data.find(b"\x00\x00\x01", i)
        if j < 0:
            yield data[i:]
            return
        end = j - 1 if data[j - 1] == 0 else j  # a 4-byte start code's leading zero
        if end > i:
            yield data[i:end]
        i = j + 3


def nal_type(unit: bytes) -> int:
    return unit[0] & 0x1F if unit else -1


def types(data: bytes) -> list[int]:
    """The NAL unit types of an Annex B buffer, in order."""
    return [nal_type(u) for u in nal_units(data)]


def is_keyframe(data: bytes) -> bool:
    """Whether an Annex B access unit holds an IDR slice."""
    return NAL_IDR in types(data)


def join(units: list[bytes]) -> bytes:
    return b"".join(START + u for u in units)


def to_annexb(data: bytes, length_size: int) -> bytes:
    """Length-prefixed NAL units (MP4's ``avcC`` form, ``length_size`` 1, 2 or 4) as Annex B."""
    if length_size not in (1, 2, 4):
        raise BitstreamError(f"NAL length size {length_size}: must be 1, 2 or 4")
    units = []
    i, n = 0, len(data)
    while i < n:
        if i + length_size > n:
            raise BitstreamError(f"truncated NAL length at byte {i}")
        size = int.from_bytes(data[i : i + length_size], "big")
        i += length_size
        if size == 0 or i + size > n:
            raise BitstreamError(f"NAL unit of {size} bytes at byte {i} runs past the packet")
        units.append(data[i : i + size])
        i += size
    return join(units)


def parse_avcc(extradata: bytes) -> tuple[int, list[bytes], list[bytes]]:
    """An ``avcC`` record: (NAL length size, SPS units, PPS units)."""
    if len(extradata) < 7 or extradata[0] != 1:
        raise BitstreamError("not an avcC record (version 1)")
    length_size = (extradata[4] & 0x03) + 1
    i = 5
    out: list[list[bytes]] = [[], []]
    for which in (0, 1):
        if i >= len(extradata):
            raise BitstreamError("truncated avcC record")
        count = extradata[i] & (0x1F if which == 0 else 0xFF)
        i += 1
        for _ in range(count):
            size = int.from_bytes(extradata[i : i + 2], "big")
            unit = extradata[i + 2 : i + 2 + size]
            if len(unit) != size:
                raise BitstreamError("truncated avcC record")
            out[which].append(unit)
            i += 2 + size
    return length_size, out[0], out[1]


class ParameterSets:
    """The newest SPS and PPS of a stream; ``ensure`` gives a keyframe the ones it lacks."""

    def __init__(self, extradata: bytes = b"") -> None:
        self.sps: list[bytes] = []
        self.pps: list[bytes] = []
        self.length_size = 0  # 0: the packets are Annex B already
        if extradata[:1] == b"\x01":
            self.length_size, self.sps, self.pps = parse_avcc(extradata)
        elif extradata:
            self._remember(list(nal_units(extradata)))

    def _remember(self, units: list[bytes]) -> None:
        sps = [u for u in units if nal_type(u) == NAL_SPS]
        pps = [u for u in units if nal_type(u) == NAL_PPS]
        if sps:
            self.sps = sps
        if pps:
            self.pps = pps

    def annexb(self, packet: bytes) -> bytes:
        """A demuxed packet as Annex B (converted when the container stores lengths)."""
        return to_annexb(packet, self.length_size) if self.length_size else packet

    def ensure(self, access_unit: bytes) -> tuple[bytes, bool]:
        """(the access unit with SPS/PPS in front if it is a keyframe without them, keyframe)."""
        units = list(nal_units(access_unit))
        kinds = {nal_type(u) for u in units}
        self._remember(units)
        if NAL_IDR not in kinds:
            return access_unit, False
        if NAL_SPS in kinds and NAL_PPS in kinds or not (self.sps and self.pps):
            return access_unit, True
        lead = [u for u in units if nal_type(u) == NAL_AUD]
        rest = [u for u in units if nal_type(u) not in (NAL_AUD, NAL_SPS, NAL_PPS)]
        return join([*lead, *self.sps, *self.pps, *rest]), True

    def extradata(self) -> bytes:
        """The parameter sets as Annex B (what a decoder or muxer takes as extradata)."""
        return join([*self.sps, *self.pps])
