"""The surface page plays H.264 cameras with WebCodecs in headless Chromium (Debian's, through
Playwright), a real teleop process on a real bus fed by an x264 encoder (PyAV, the simulated
cameras' encoder): access units on ``camera/<name>/video`` -> the page's WebSocket -> a
VideoDecoder configured from the SPS -> a canvas. A JPEG camera stays MJPEG, and an H.264
camera falls back to its JPEGs when the page has no WebCodecs or its WebCodecs cannot decode
the stream."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from shared.messages import CompressedVideo, Time
from shared.topics import topic
from shared.video.annexb import NAL_SPS, nal_type, nal_units
from shared.video.h264 import H264Encoder

VIDEO = topic("camera/{camera}/video")
SHADE = 200  # the video's grey: the decoded canvas must show it


class VideoPublisher:
    """One camera's H.264 at 10 fps (a keyframe with SPS/PPS every 10 frames), until stopped."""

    def __init__(self, bus, camera: str, size=(320, 240), mangle=None) -> None:
        self.bus, self.camera, self.size = bus, camera, size
        self.encoder = H264Encoder(size[0], size[1], 10.0, gop=10)
        self.mangle = mangle or (lambda data: data)
        self.sent = 0
        self.sps: bytes = b""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        w, h = self.size
        while not self._stop.is_set():
            img = np.full((h, w, 3), SHADE, np.uint8)
            x = 10 + 7 * self.sent % (w - 40)
            img[h // 2 - 15 : h // 2 + 15, x : x + 30] = (0, 0, 255)  # a red square moving
            stamp = time.time_ns()
            for unit in self.encoder.encode(img, stamp):
                if unit.keyframe and not self.sps:
                    self.sps = next(u for u in nal_units(unit.data) if nal_type(u) == NAL_SPS)
                msg = CompressedVideo(
                    timestamp=Time.from_ns(stamp),
                    frame_id=f"camera_{self.camera}",
                    data=self.mangle(unit.data),
                    format="h264",
                    sequence=self.sent,
                )
                self.bus.publish(VIDEO, msg, camera=self.camera)
                self.sent += 1
            time.sleep(0.1)

    def codec(self) -> str:
        return "avc1." + self.sps[1:4].hex().upper()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


@pytest.fixture
def video(bus_factory):
    bus = bus_factory("video-publisher")
    started: list[VideoPublisher] = []

    def start(camera: str, **kw) -> VideoPublisher:
        started.append(VideoPublisher(bus, camera, **kw))
        return started[-1]

    yield start
    for p in started:
        p.stop()


def stats(page) -> dict:
    return page.evaluate("() => JSON.parse(JSON.stringify(window.seapickVideo))")


def wait_decoded(page, camera: str, frames: int) -> None:
    page.wait_for_function(
        f"() => (window.seapickVideo['{camera}'] || {{}}).decoded >= {frames}"
        f" || (window.seapickVideo['{camera}'] || {{}}).mode === 'mjpeg'",
        timeout=30000,
    )


def wait_mjpeg(page, camera: str) -> dict:
    """The camera shown as MJPEG (its <img> has a frame); its entry in window.seapickVideo."""
    page.wait_for_function(
        f"() => (window.seapickVideo['{camera}'] || {{}}).mode === 'mjpeg'"
        f" && document.querySelector('img.camera[data-camera=\"{camera}\"]').naturalWidth > 0",
        timeout=30000,
    )
    return stats(page)[camera]


def test_the_page_decodes_h264_with_webcodecs_and_keeps_jpeg_cameras_on_mjpeg(
    chromium, page_station, video
):
    port, _ = page_station  # JPEG frames for both cameras, as a camera service's image_fps
    side = video("side")
    page = chromium.new_page()
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function(
            "() => window.seapickVideo && window.seapickVideo.side", timeout=30000
        )
        # what this Chromium's WebCodecs says about the stream the camera sends
        codec = side.codec()
        supported = page.evaluate(
            "async (c) => typeof VideoDecoder === 'function'"
            " && (await VideoDecoder.isConfigSupported({codec: c, optimizeForLatency: true})).supported",
            codec,
        )
        print(f"Chromium's VideoDecoder.isConfigSupported({codec!r}): {supported}")
        wait_decoded(page, "side", 20)
        got = stats(page)
        if supported:
            # decoded in the page: frames counted, the SPS's codec string, the size, the pixels
            side_stat = got["side"]
            assert side_stat["mode"] == "h264", side_stat
            assert side_stat["codec"] == codec
            assert (side_stat["width"], side_stat["height"]) == (320, 240)
            assert side_stat["decoded"] >= 20 and side_stat["errors"] == 0
            page.wait_for_function(
                "() => document.querySelector('.camera-slot[data-camera=\"side\"]')"
                ".classList.contains('live')",
                timeout=15000,
            )
            corner = page.evaluate(
                "() => Array.from(document.querySelector('canvas.camera[data-camera=\"side\"]')"
                ".getContext('2d').getImageData(5, 5, 1, 1).data)"
            )
            assert all(abs(v - SHADE) < 12 for v in corner[:3]), corner  # the video's grey
        else:
            # this Chromium cannot decode it: the page fell back to the camera's JPEGs
            assert got["side"]["mode"] == "mjpeg"
            assert f"cannot decode {codec}" in got["side"]["reason"]
            wait_mjpeg(page, "side")
        # the JPEG camera is MJPEG whatever the browser can do
        top = wait_mjpeg(page, "top")
        assert top["reason"] == "the camera sends JPEG"
        state = page.evaluate("() => fetch('/api/state').then((r) => r.json())")
        assert {c["name"]: c["video"] for c in state["cameras"]} == {"side": True, "top": False}
    finally:
        page.close()


def test_without_webcodecs_an_h264_camera_falls_back_to_mjpeg(chromium, page_station, video):
    port, _ = page_station
    video("side")
    context = chromium.new_context()
    context.add_init_script("delete window.VideoDecoder")  # a browser without WebCodecs
    page = context.new_page()
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        side = wait_mjpeg(page, "side")
        assert side["reason"] == "this browser has no WebCodecs VideoDecoder"
        w = page.evaluate(
            "() => document.querySelector('img.camera[data-camera=\"side\"]').naturalWidth"
        )
        assert w == 320  # the side camera's JPEGs (the conftest publisher's)
    finally:
        context.close()


def _bad_profile(data: bytes) -> bytes:
    """The SPS's profile_idc made one no decoder knows (the rest stays H.264)."""
    i = data.find(b"\x00\x00\x01\x67")
    return data if i < 0 else data[: i + 4] + b"\x07" + data[i + 5 :]


def test_an_h264_stream_the_browser_cannot_decode_falls_back_to_mjpeg(
    chromium, page_station, video
):
    port, _ = page_station
    video("top", size=(160, 120), mangle=_bad_profile)
    page = chromium.new_page()
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function(
            "() => (window.seapickVideo.top || {}).mode === 'mjpeg'"
            " && window.seapickVideo.top.reason !== 'the camera sends JPEG'",
            timeout=30000,
        )
        top = wait_mjpeg(page, "top")
        assert top["reason"].startswith("this browser's WebCodecs cannot decode avc1.07"), top
        w = page.evaluate(
            "() => document.querySelector('img.camera[data-camera=\"top\"]').naturalWidth"
        )
        assert w == 160
    finally:
        page.close()
