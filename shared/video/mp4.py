"""Annex B access units into an MP4 without re-encoding (PyAV remux).

The first unit written must be a keyframe with its SPS/PPS (earlier ones cannot be decoded and
are refused by ``add``: the caller counts them); its picture size comes from decoding it.
Presentation times are the units' own (ns, any origin: the first becomes 0), kept strictly
increasing as MP4 needs.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av

from shared.video.annexb import ParameterSets

NS = 1_000_000_000
TIME_BASE = Fraction(1, 90_000)


class Mp4Writer:
    def __init__(self, path: Path, fps_hint: float = 30.0) -> None:
        self.path, self.fps_hint = path, fps_hint
        self.params = ParameterSets()
        self._out: av.container.OutputContainer | None = None
        self._stream = None
        self._first_ns = 0
        self._last_pts = -1
        self.frames = 0
        self.size = (0, 0)

    def add(self, data: bytes, keyframe: bool, pts_ns: int) -> bool:
        """Write one access unit; False (nothing written) before the first keyframe."""
        data, key = self.params.ensure(data)
        keyframe = keyframe or key
        if self._out is None:
            if not keyframe or not (self.params.sps and self.params.pps):
                return False
            self._open(data, pts_ns)
        pts = max(round((pts_ns - self._first_ns) * TIME_BASE.denominator / NS), self._last_pts + 1)
        self._last_pts = pts
        packet = av.Packet(data)
        packet.pts = packet.dts = pts
        packet.time_base = TIME_BASE
        packet.is_keyframe = keyframe
        packet.stream = self._stream
        self._out.mux(packet)
        self.frames += 1
        return True

    def _open(self, keyframe: bytes, pts_ns: int) -> None:
        decoder = av.CodecContext.create("h264", "r")
        pictures = decoder.decode(av.Packet(keyframe)) + decoder.decode(None)
        if not pictures:
            raise ValueError("the first keyframe does not decode: not H.264?")
        self.size = (pictures[0].width, pictures[0].height)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._out = av.open(str(self.path), "w", format="mp4")
        stream = self._out.add_stream("h264", rate=max(round(self.fps_hint), 1))
        stream.width, stream.height = self.size
        stream.codec_context.extradata = self.params.extradata()
        stream.time_base = TIME_BASE
        self._stream = stream
        self._first_ns = pts_ns

    def close(self) -> None:
        if self._out is not None:
            self._out.close()
            self._out = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
