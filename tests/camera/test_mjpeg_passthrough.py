"""MJPEG sources pass their JPEGs through byte for byte (no decode, no re-encode): a file of
JPEGs and an HTTP MJPEG stream, as real processes on real Zenoh."""

from __future__ import annotations

from services.camera.jpeg import jpeg_size
from shared.messages import CompressedImage
from tests.camera.media import HttpMjpeg, make_jpegs
from tests.camera.test_camera_service import Watch, camera
from tests.foundation.stack import stop, wait_for


def _published(watch: Watch, name: str) -> list[CompressedImage]:
    return [m for _, m in watch.frames.get(name, [])]


def _assert_passed_through(frames: list[CompressedImage], jpegs: list[bytes]) -> None:
    index = {j: i for i, j in enumerate(jpegs)}
    positions = [index.get(f.data) for f in frames]
    assert None not in positions, "a published frame is not one of the source's JPEGs"
    # in the camera's order: a loaded machine may lose frames (video is sent with congestion
    # control DROP: seen, 8 in a row beside busy loops), none is altered, repeated or reordered
    sequences = [f.sequence for f in frames]
    assert all(a < b for a, b in zip(sequences, sequences[1:], strict=False)), sequences


def test_a_file_of_jpegs_is_published_byte_for_byte(router, child_env, bus_factory, tmp_path):
    jpegs = make_jpegs(12)
    path = tmp_path / "dive.mjpeg"
    path.write_bytes(b"".join(jpegs))
    watch = Watch(bus_factory("observer"))
    proc = camera(router, child_env, "camera_mj", name="mj", source=str(path), fps=20.0)
    try:
        wait_for(lambda: watch.count("mj") >= 30, 30, what="30 frames (the file loops)")
        frames = _published(watch, "mj")
        _assert_passed_through(frames, jpegs)
        assert {f.data for f in frames} == set(jpegs)  # every JPEG of the file, looping
        wait_for(lambda: "camera_mj" in watch.health, 10, what="health")
        assert watch.health["camera_mj"].figures["encode_ms"] == 0.0  # nothing was encoded
    finally:
        stop(proc)


def test_an_http_mjpeg_stream_is_published_byte_for_byte(router, child_env, bus_factory):
    jpegs = make_jpegs(10, (320, 240))
    server = HttpMjpeg(jpegs, fps=20.0)
    watch = Watch(bus_factory("observer"))
    proc = camera(router, child_env, "camera_ip", name="ip", source=server.url)
    try:
        wait_for(lambda: watch.count("ip") >= 25, 30, what="25 frames from the HTTP stream")
        frames = _published(watch, "ip")
        _assert_passed_through(frames, jpegs)
        assert all(f.format == "jpeg" and f.frame_id == "camera_ip" for f in frames)
    finally:
        stop(proc)
        server.close()


def test_a_resize_still_decodes_and_encodes(router, child_env, bus_factory, tmp_path):
    jpegs = make_jpegs(6)
    path = tmp_path / "dive.mjpeg"
    path.write_bytes(b"".join(jpegs))
    watch = Watch(bus_factory("observer"))
    proc = camera(
        router, child_env, "camera_small", name="small", source=str(path), width=80, fps=20.0
    )
    try:
        wait_for(lambda: watch.count("small") >= 5, 30, what="resized frames")
        frames = _published(watch, "small")
        assert not {f.data for f in frames} & set(jpegs)
        assert {jpeg_size(f.data) for f in frames} == {(80, 60)}
    finally:
        stop(proc)
