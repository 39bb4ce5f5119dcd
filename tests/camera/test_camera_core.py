"""The camera service's pure parts: JPEG headers, sources, backoff, rates, calibration."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.camera import calibration as calib
from services.camera import jpeg
from services.camera.backoff import Backoff
from services.camera.capture import Frame, LatestSlot
from services.camera.meter import FrameMeter
from services.camera.source import SourceError, parse_source
from shared.messages.camera import pinhole_calibration


def jpeg_of(w: int, h: int, progressive: bool = False) -> bytes:
    img = (np.random.default_rng(0).uniform(0, 255, (h, w, 3))).astype(np.uint8)
    params = [cv2.IMWRITE_JPEG_QUALITY, 80, cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    return cv2.imencode(".jpg", img, params)[1].tobytes()


@pytest.mark.parametrize(
    "w, h, progressive", [(640, 480, False), (33, 17, True), (1280, 720, False)]
)
def test_jpeg_size_reads_the_frame_header(w, h, progressive):
    assert jpeg.jpeg_size(jpeg_of(w, h, progressive)) == (w, h)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_garbage_is_a_clear_jpeg_error_never_a_crash(data):
    try:
        w, h = jpeg.jpeg_size(data)
    except jpeg.JpegError as exc:
        assert str(exc)
    else:
        assert w > 0 and h > 0


def test_truncated_and_foreign_bytes_are_refused():
    good = jpeg_of(64, 48)
    with pytest.raises(jpeg.JpegError, match="no start-of-image"):
        jpeg.jpeg_size(b"\x89PNG\r\n")
    with pytest.raises(jpeg.JpegError):
        jpeg.jpeg_size(good[:10])
    with pytest.raises(jpeg.JpegError, match="could not decode"):
        jpeg.decode(b"not an image")


@pytest.mark.parametrize(
    "asked, src, out",
    [
        ((0, 0), (640, 480), (640, 480)),
        ((320, 0), (640, 480), (320, 240)),
        ((0, 120), (640, 480), (160, 120)),
        ((100, 100), (640, 480), (100, 100)),
    ],
)
def test_output_size(asked, src, out):
    assert jpeg.target_size(*asked, *src) == out
    assert jpeg.fit(np.zeros((src[1], src[0], 3), np.uint8), *asked).shape[:2] == (out[1], out[0])


@pytest.mark.parametrize(
    "text, kind, target",
    [
        ("sim", "sim", ""),
        ("0", "device", "0"),
        ("/dev/video2", "device", "/dev/video2"),
        ("device:1", "device", "1"),
        (
            "rtsp://192.168.2.2:8554/video_stream__dev_video2",
            "stream",
            "rtsp://192.168.2.2:8554/video_stream__dev_video2",
        ),
        ("udp://0.0.0.0:5600", "stream", "udp://0.0.0.0:5600"),
        ("gst:videotestsrc ! appsink", "stream", "gst:videotestsrc ! appsink"),
        ("dive.mp4", "file", "dive.mp4"),
        ("file:later.bin", "file", "later.bin"),
        ("folder:frames", "folder", "frames"),
    ],
)
def test_sources_are_recognised(text, kind, target):
    spec = parse_source(text)
    assert (spec.kind, spec.target) == (kind, target)


def test_an_existing_folder_is_an_image_folder(tmp_path):
    assert parse_source(str(tmp_path)).kind == "folder"


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "empty"),
        ("ftp://host/x", "unknown URL scheme"),
        ("device:camera", r"index \(0\) or a node"),
        ("no/such/thing", "no such file or folder"),
        ("file:", "nothing after"),
    ],
)
def test_sources_that_name_nothing_are_refused(text, words):
    with pytest.raises(SourceError, match=words):
        parse_source(text)


def test_backoff_doubles_to_its_cap_and_resets():
    b = Backoff(0.5, 3.0)
    assert [b.failed() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    b.succeeded()
    assert b.failed() == 0.5
    with pytest.raises(ValueError):
        Backoff(2.0, 1.0)


def test_meter_rate_drops_and_age():
    m = FrameMeter(window_s=2.0)
    for i in range(41):
        m.frame(i * 0.05, encode_ms=2.0)
    assert m.fps(2.0) == pytest.approx(20.0)
    assert m.encode_ms() == 2.0 and m.last_frame_age(3.0) == pytest.approx(1.0)
    assert m.fps(10.0) == 0.0 and m.last_frame_age(10.0) == pytest.approx(8.0)
    m.dropped(3)
    assert m.drops == 3 and m.frames == 41


def test_latest_slot_keeps_only_the_newest():
    slot = LatestSlot()
    f = [Frame(i, b"", 1, 1, 0.0) for i in range(3)]
    assert slot.put(f[0]) == (True, False)
    assert slot.put(f[1]) == (False, True)
    assert slot.take() is f[1] and slot.take() is None


def test_calibration_scales_with_the_output_size():
    full = pinhole_calibration(640, 480, math.radians(80), "camera_top")
    half = calib.scaled(full, 320, 240)
    assert pytest.approx(pinhole_calibration(320, 240, math.radians(80), "camera_top").K) == half.K
    assert half.P[0] == pytest.approx(full.P[0] / 2) and (half.width, half.height) == (320, 240)


def test_calibration_file_from_opencv(tmp_path):
    path = str(tmp_path / "cal.yaml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1280)
    fs.write("image_height", 720)
    fs.write("camera_matrix", np.array([[900.0, 0, 640], [0, 905.0, 360], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.array([[-0.2, 0.05, 0.001, 0.0, 0.0]]))
    fs.release()
    cal = calib.load_file(path, "camera_top")
    assert cal.K == [900.0, 0, 640, 0, 905.0, 360, 0, 0, 1] and cal.D[0] == -0.2
    out = calib.for_output(640, 360, "camera_top", 1.0, cal)
    assert out.K[0] == pytest.approx(450.0) and out.frame_id == "camera_top"


@pytest.mark.parametrize(
    "content, words",
    [
        (None, "no such file"),
        ("%YAML:1.0\nimage_width: 10\n", "camera_matrix must be a 3x3"),
        (
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [1,0,0,0,1,0,0,0,1]\n",
            "image_width and image_height",
        ),
    ],
)
def test_bad_calibration_files_are_refused_clearly(tmp_path, content, words):
    path = tmp_path / "bad.yaml"
    if content is not None:
        path.write_text(content)
    with pytest.raises(calib.CalibrationError, match=words):
        calib.load_file(str(path), "camera_top")
