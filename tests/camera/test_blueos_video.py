"""BlueOS's video form: ``video/<name>/stream``, ``application/cdr;foxglove.CompressedVideo``.
seapick's CDR is checked against an independent CDR codec (rosbags), both ways, and a camera
process with ``blueos_video`` is read off Zenoh with it."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from shared.messages import CompressedVideo, Time
from shared.messages.cdr import ENCODING, CdrError, decode_video, encode_video
from shared.video.annexb import nal_units
from tests.camera.media import make_h264, write_h264_file
from tests.camera.test_camera_service import camera
from tests.camera.test_h264_passthrough import VideoWatch
from tests.foundation.stack import stop, wait_for

ROS_TYPE = "foxglove_msgs/msg/CompressedVideo"
MSG = "builtin_interfaces/Time timestamp\nstring frame_id\nuint8[] data\nstring format\n"


@pytest.fixture(scope="module")
def typestore():
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(MSG, ROS_TYPE))
    return store


@pytest.mark.parametrize("frame_id", ["", "c", "camera_top", "camera_side_x"])
@pytest.mark.parametrize("size", [0, 1, 5, 4096])
def test_seapick_cdr_is_what_rosbags_reads_and_writes(typestore, frame_id, size):
    data = bytes(np.random.default_rng(size).integers(0, 255, size, np.uint8))
    msg = CompressedVideo(
        timestamp=Time(sec=1_790_000_000, nsec=123_456_789),
        frame_id=frame_id,
        data=data,
        format="h264",
    )
    raw = encode_video(msg)
    ros = typestore.deserialize_cdr(raw, ROS_TYPE)
    assert (ros.timestamp.sec, ros.timestamp.nanosec) == (1_790_000_000, 123_456_789)
    assert (ros.frame_id, bytes(ros.data), ros.format) == (frame_id, data, "h264")
    # and what a ROS / BlueOS side writes, seapick reads (the same bytes, too)
    cls, t = typestore.types[ROS_TYPE], typestore.types["builtin_interfaces/msg/Time"]
    back = typestore.serialize_cdr(
        cls(
            timestamp=t(sec=1_790_000_000, nanosec=123_456_789),
            frame_id=frame_id,
            data=np.frombuffer(data, np.uint8),
            format="h264",
        ),
        ROS_TYPE,
    )
    assert bytes(back) == raw and decode_video(back) == msg


@pytest.mark.parametrize(
    "raw, words",
    [
        (b"", "encapsulation header missing"),
        (b"\x00\x07\x00\x00", "not plain CDR"),
        (encode_video(CompressedVideo(timestamp=Time(sec=1, nsec=2), frame_id="x",
                                      data=b"abc", format="h264"))[:-3], "truncated"),
    ],
)  # fmt: skip
def test_bad_cdr_is_a_clear_error(raw, words):
    with pytest.raises(CdrError, match=words):
        decode_video(raw)


def test_a_camera_publishes_the_blueos_form(router, child_env, bus_factory, tmp_path, typestore):
    units = make_h264(30, (160, 120), 30.0, gop=10)
    path = write_h264_file(tmp_path / "dive.h264", units)
    obs = bus_factory("observer")
    videos = VideoWatch(obs)
    got: list[tuple[str, str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            got.append((str(sample.key_expr), str(sample.encoding), bytes(sample.payload)))

    sub = obs.session.declare_subscriber("video/*/stream", on_sample)
    proc = camera(
        router,
        child_env,
        "camera_b",
        name="b",
        source=str(path),
        fps=30.0,
        image_fps=0.0,
        blueos_video=True,
        blueos_name="seapick_b",
    )
    try:
        wait_for(lambda: len(got) >= 40 and videos.count("b") >= 40, 60, what="both forms")
        with lock:
            samples = list(got)
        assert {k for k, _, _ in samples} == {"video/seapick_b/stream"}
        assert {e for _, e, _ in samples} == {ENCODING}
        source = {tuple(nal_units(u)) for u, _, _ in units}
        decoded = [typestore.deserialize_cdr(raw, ROS_TYPE) for _, _, raw in samples]
        assert all(d.format == "h264" and d.frame_id == "camera_b" for d in decoded)
        assert all(tuple(nal_units(bytes(d.data))) in source for d in decoded)
        # the same units as the seapick form, with the same stamps
        stamps = {m.timestamp.to_ns(): m.data for m in videos.msgs["b"]}
        both = [d for d in decoded if d.timestamp.sec * 10**9 + d.timestamp.nanosec in stamps]
        assert len(both) >= 30
        for d in both:
            assert bytes(d.data) == stamps[d.timestamp.sec * 10**9 + d.timestamp.nanosec]
    finally:
        sub.undeclare()
        stop(proc)
