"""H.264 encode and decode with PyAV (FFmpeg): the simulated cameras' encoder, the camera
service's decoder (JPEGs for perception from a video source), tests and benchmarks.

The encoder makes what Foxglove and WebCodecs play: baseline-like low-latency H.264 (x264
``ultrafast``/``zerolatency``: no B-frames, no lookahead), Annex B, a keyframe every
``gop`` frames with its SPS/PPS in front, one access unit per ``encode`` call.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import av
import numpy as np

from shared.video.annexb import ParameterSets

NS = 1_000_000_000
TIME_BASE = Fraction(1, 90_000)  # RTP's and MPEG-TS's video clock


@dataclass(frozen=True)
class AccessUnit:
    data: bytes  # Annex B, SPS/PPS in front of a keyframe
    keyframe: bool
    pts_ns: int


class H264Encoder:
    """BGR frames in, access units out (one per frame: zerolatency has no frame delay)."""

    def __init__(
        self, width: int, height: int, fps: float, gop: int = 30, crf: int = 26, threads: int = 1
    ) -> None:
        if width % 2 or height % 2:
            raise ValueError(
                f"H.264 (yuv420p) needs an even width and height, got {width}x{height}"
            )
        ctx = av.CodecContext.create("libx264", "w")
        ctx.width, ctx.height, ctx.pix_fmt = width, height, "yuv420p"
        ctx.time_base = TIME_BASE
        ctx.framerate = Fraction(fps).limit_denominator(1000)
        ctx.thread_count = threads
        ctx.options = {
            "preset": "ultrafast",
            "tune": "zerolatency",
            "g": str(max(gop, 1)),
            "bf": "0",
            "crf": str(crf),
        }
        self.ctx = ctx
        self.fps = fps
        self.params = ParameterSets()
        self._last_pts = -1

    def encode(self, bgr: np.ndarray, pts_ns: int) -> list[AccessUnit]:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
        pts = max(int(pts_ns * TIME_BASE.denominator // NS), self._last_pts + 1)
        self._last_pts = frame.pts = pts
        return [self._unit(p) for p in self.ctx.encode(frame)]

    def flush(self) -> list[AccessUnit]:
        return [self._unit(p) for p in self.ctx.encode(None)]

    def _unit(self, packet: av.Packet) -> AccessUnit:
        data, key = self.params.ensure(bytes(packet))
        pts_ns = int((packet.pts or 0) * NS * TIME_BASE.numerator // TIME_BASE.denominator)
        return AccessUnit(data, key or packet.is_keyframe, pts_ns)


class H264Decoder:
    """Annex B access units in, BGR frames out; a broken stream waits for the next keyframe."""

    def __init__(self, threads: int = 1) -> None:
        self.ctx = av.CodecContext.create("h264", "r")
        self.ctx.thread_count = threads
        self.errors = 0

    def decode(self, data: bytes) -> list[np.ndarray]:
        try:
            frames = self.ctx.decode(av.Packet(data))
        except av.FFmpegError:
            self.errors += 1
            return []
        return [f.to_ndarray(format="bgr24") for f in frames]
