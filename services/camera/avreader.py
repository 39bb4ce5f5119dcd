"""Streams and video files through PyAV (FFmpeg's demuxers): RTSP, HTTP MJPEG, UDP/RTP/TCP,
MP4/MKV/AVI, raw ``.h264`` and ``.mjpeg`` files.

What the source compressed is not touched: an MJPEG source's packets are its JPEGs, byte for
byte; an H.264 source's packets become Annex B access units (converted from MP4's
length-prefixed form, SPS/PPS put in front of a keyframe that lacks them) with the source's
own presentation time. Anything else, and H.264 when ``codec = "jpeg"``, is decoded to BGR.
"""

from __future__ import annotations

import os
from collections import deque

import av

from services.camera.readers import Captured, Reader, check_present
from services.camera.source import BadFrame, SourceGone, SourceSpec
from shared.video.annexb import BitstreamError, ParameterSets

NS = 1_000_000_000


def _reason(exc: BaseException) -> str:
    text = getattr(exc, "strerror", None) or str(exc)
    return text.split(": '", 1)[0]  # PyAV appends the URL, which the caller names already


class AvReader(Reader):
    def __init__(
        self,
        spec: SourceSpec,
        width: int,
        height: int,
        fps: float,
        loop: bool,
        timeout_s: float,
        codec: str = "auto",
        rtsp_transport: str = "tcp",
    ) -> None:
        self.spec, self.loop, self.codec = spec, loop, codec
        self.timeout_s, self.rtsp_transport = timeout_s, rtsp_transport
        self.paced = spec.kind == "file"
        if spec.kind == "file" and not os.path.isfile(spec.target):
            raise SourceGone(f"no video file {spec.target}")
        self._pending: deque[Captured] = deque()
        self.container: av.container.InputContainer | None = None
        self._open()

    def _options(self) -> dict[str, str]:
        target = self.spec.target.lower()
        if target.startswith(("rtsp://", "rtsps://")) and self.rtsp_transport != "auto":
            return {"rtsp_transport": self.rtsp_transport}
        return {}

    def _open(self) -> None:
        try:
            self.container = av.open(
                self.spec.target,
                options=self._options(),
                timeout=(self.timeout_s, self.timeout_s),
            )
        except (av.FFmpegError, OSError) as exc:
            raise SourceGone(f"cannot open {self.spec.describe()}: {_reason(exc)}") from None
        if not self.container.streams.video:
            self.release()
            raise SourceGone(f"{self.spec.describe()} has no video stream")
        self.stream = self.container.streams.video[0]
        cc = self.stream.codec_context
        self.source_codec = cc.name
        if cc.name == "mjpeg":
            self.mode = "jpeg"
        elif cc.name == "h264" and self.codec != "jpeg":
            self.mode = "video"
        else:
            self.mode = "decode"
        try:
            self.params = ParameterSets(bytes(cc.extradata or b""))
        except BitstreamError as exc:
            self.release()
            raise SourceGone(f"{self.spec.describe()}: {exc}") from None
        self.size = (cc.width, cc.height)
        rate = self.stream.average_rate or self.stream.guessed_rate
        self.fps = float(rate) if rate and 0 < float(rate) < 1000 else 0.0
        self._packets = self.container.demux(self.stream)

    def read(self) -> Captured:
        while not self._pending:
            try:
                packet = next(self._packets)
            except StopIteration:
                self._ended()
                continue
            except av.EOFError:
                self._ended()
                continue
            except av.FFmpegError as exc:
                raise SourceGone(f"{self.spec.describe()}: {_reason(exc)}") from None
            if packet.size:
                self._take(packet)
        return self._pending.popleft()

    def _take(self, packet: av.Packet) -> None:
        pts = packet.pts if packet.pts is not None else packet.dts
        pts_ns = None if pts is None else int(pts * packet.time_base * NS)
        if self.mode == "jpeg":
            self._pending.append(Captured(jpeg=bytes(packet)))
            return
        if self.mode == "video":
            try:
                unit, key = self.params.ensure(self.params.annexb(bytes(packet)))
            except BitstreamError as exc:
                raise BadFrame(f"{self.spec.describe()}: {exc}") from None
            self._pending.append(Captured(video=unit, keyframe=key, pts_ns=pts_ns))
            return
        try:
            frames = self.stream.codec_context.decode(packet)
        except av.FFmpegError as exc:
            raise BadFrame(f"{self.spec.describe()}: {_reason(exc)}") from None
        for f in frames:
            self._pending.append(Captured(image=f.to_ndarray(format="bgr24"), pts_ns=pts_ns))

    def _ended(self) -> None:
        if self.spec.kind == "file" and self.loop and os.path.isfile(self.spec.target):
            self.release()  # end of the clip: from the top
            self._open()
            return
        raise SourceGone(f"{self.spec.describe()} ended")

    def check_present(self) -> None:
        check_present(self.spec)

    def release(self) -> None:
        if self.container is not None:
            self.container.close()
            self.container = None
