"""H.264 passes through as foxglove.CompressedVideo: from a loopback RTSP server (real RTSP,
RTP over TCP, FFmpeg's client), an MP4 file (length-prefixed units) and a raw .h264 file.
Each message is one access unit in Annex B, keyframes carry SPS/PPS, the stamps keep the
source's spacing, the stream decodes frame by frame, and JPEGs for perception come at
image_fps."""

from __future__ import annotations

import statistics
import time

import av
import pytest

from services.camera.jpeg import jpeg_size
from shared.messages import CompressedVideo
from shared.topics import topic
from shared.video.annexb import NAL_IDR, NAL_PPS, NAL_SPS, nal_units, types
from tests.camera.media import keyframe_run, make_h264, write_h264_file, write_mp4
from tests.camera.rtsp import RtspServer
from tests.camera.test_camera_service import Watch, camera
from tests.foundation.stack import stop, wait_for

VIDEO = topic("camera/{camera}/video")
FPS = 30.0


class VideoWatch:
    def __init__(self, bus) -> None:
        self.msgs: dict[str, list[CompressedVideo]] = {}
        bus.subscribe(VIDEO, self._on, with_key=True)

    def _on(self, msg: CompressedVideo, key: str) -> None:
        self.msgs.setdefault(key.split("/")[3], []).append(msg)

    def count(self, name: str) -> int:
        return len(self.msgs.get(name, []))


def check_stream(
    msgs: list[CompressedVideo],
    units: list[tuple[bytes, bool, int]],
    skip: int = 20,
    min_run: int = 20,
) -> None:
    """The published units are the source's (NAL for NAL), decodable, with SPS/PPS on keys."""
    source = {tuple(nal_units(u)): i for i, (u, _, _) in enumerate(units)}
    # from a keyframe after the start (FFmpeg's probing hands the first units over in a burst),
    # the longest stretch without a unit lost to Zenoh's DROP (a loaded machine)
    msgs = keyframe_run(msgs[skip:])
    assert len(msgs) >= min_run, f"only {len(msgs)} consecutive units"
    positions = [source.get(tuple(nal_units(m.data))) for m in msgs]
    assert None not in positions, "a published access unit is not one of the source's"
    steps = {(b - a) % len(units) for a, b in zip(positions, positions[1:], strict=False)}
    assert steps == {1}, f"units skipped or reordered by the camera: {steps}"
    assert all(m.format == "h264" and m.data[:4] == b"\x00\x00\x00\x01" for m in msgs)
    for m in msgs:
        kinds = types(m.data)
        if NAL_IDR in kinds:
            assert NAL_SPS in kinds and NAL_PPS in kinds, kinds
    decoder = av.CodecContext.create("h264", "r")
    frames = sum(len(decoder.decode(av.Packet(m.data))) for m in msgs)
    assert frames == len(msgs)  # one picture per message, from the first keyframe on
    # stamps from the source: its 1/30 s spacing, not the arrival times
    gaps = [b.stamp_ns - a.stamp_ns for a, b in zip(msgs, msgs[1:], strict=False)]
    assert statistics.median(gaps) == pytest.approx(1e9 / FPS, abs=0.2e6)


def test_an_rtsp_stream_passes_through_as_compressed_video(router, child_env, bus_factory):
    units = make_h264(45, (320, 240), FPS, gop=15)
    server = RtspServer(units, FPS)
    obs = bus_factory("observer")
    videos, images = VideoWatch(obs), Watch(obs)
    proc = camera(router, child_env, "camera_ip", name="ip", source=server.url, image_fps=4.0)
    try:
        wait_for(lambda: videos.count("ip") >= 100, 60, what="100 access units over RTSP")
        check_stream(videos.msgs["ip"], units)
        # pixels for perception: JPEGs decoded from the video, at most image_fps (stream time)
        wait_for(lambda: images.count("ip") >= 3, 30, what="JPEGs decoded from the video")
        frames = [m for _, m in images.frames["ip"]]
        stamps = [f.stamp_ns for f in frames]
        assert min(b - a for a, b in zip(stamps, stamps[1:], strict=False)) >= 0.24e9
        assert {jpeg_size(f.data) for f in frames} == {(320, 240)}
        assert server.clients >= 1
    finally:
        stop(proc)
        server.close()


@pytest.mark.parametrize("kind", ["mp4", "h264"])
def test_a_video_file_passes_through(router, child_env, bus_factory, tmp_path, kind):
    units = make_h264(40, (320, 240), FPS, gop=10)
    path = tmp_path / f"dive.{kind}"
    if kind == "mp4":
        write_mp4(path, units, FPS)
    else:
        write_h264_file(path, units)
    videos = VideoWatch(bus_factory("observer"))
    proc = camera(router, child_env, "camera_f", name="f", source=str(path), fps=FPS, image_fps=0.0)
    try:
        wait_for(lambda: videos.count("f") >= 60, 60, what="60 access units from the file")
        check_stream(videos.msgs["f"][:60], units)
    finally:
        stop(proc)


def test_codec_jpeg_decodes_h264_into_jpeg_as_before(router, child_env, bus_factory, tmp_path):
    path = write_h264_file(tmp_path / "dive.h264", make_h264(20, (320, 240), FPS, gop=10))
    obs = bus_factory("observer")
    videos, images = VideoWatch(obs), Watch(obs)
    proc = camera(router, child_env, "camera_j", name="j", source=str(path), codec="jpeg")
    try:
        wait_for(lambda: images.count("j") >= 10, 60, what="JPEG frames")
        time.sleep(0.5)
        assert videos.count("j") == 0
    finally:
        stop(proc)
