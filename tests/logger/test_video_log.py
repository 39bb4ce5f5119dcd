"""H.264 in the dive log: a real camera process streams a video file, a real logger records
camera/<name>/video as Foxglove's CompressedVideo (JSON, data in base64, the official schema
validates every message); the logged stream decodes frame by frame with PyAV, and
``seapick log export --video`` remuxes it into an MP4 with (nearly) every logged frame and the
logged stamps."""

from __future__ import annotations

import base64
import json
from types import SimpleNamespace

import av
import jsonschema
from mcap.reader import make_reader

from shared.video.annexb import NAL_IDR, types
from tests.camera.media import keyframe_run, make_h264, write_h264_file
from tests.foundation.stack import spawn_component, stop
from tests.logger.conftest import StatusWatch, foxglove_schema, seapick

TOPIC = "seapick/rov1/camera/cam/video"


def test_a_logged_video_decodes_and_exports_as_mp4(
    router, child_env, bus_factory, logger_factory, tmp_path
):
    path = write_h264_file(tmp_path / "dive.h264", make_h264(60, (320, 240), 30.0, gop=15))
    watch = StatusWatch(bus_factory("observer"))
    lp = logger_factory(pre_roll_s=0.0)
    watch.wait(lambda s: s.recording, what="the logger recording")
    cam = spawn_component(
        "services.camera",
        "camera_cam",
        router,
        child_env,
        {"name": "cam", "source": str(path), "fps": 30.0, "image_fps": 0.0},
    )
    try:
        watch.wait(lambda s: s.messages > 150, 60, what="~5 s of video recorded")
    finally:
        stop(cam)
    lp.stop()
    [mcap] = sorted((tmp_path / "logs").glob("*/*.mcap"))
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        msgs = list(reader.iter_messages(topics=[TOPIC]))
    schema, channel = msgs[0][0], msgs[0][1]
    assert schema.name == "foxglove.CompressedVideo" and schema.encoding == "jsonschema"
    assert channel.message_encoding == "json"
    official = foxglove_schema("foxglove.CompressedVideo")
    docs = [json.loads(m.data) for _, _, m in msgs]
    for doc in docs:
        jsonschema.validate(doc, official)  # what Foxglove plays
    # frame by frame from a keyframe (over a stretch no unit was lost to video's DROP in)
    units = [
        SimpleNamespace(data=base64.b64decode(d["data"]), sequence=d["sequence"]) for d in docs
    ]
    first = next(i for i, u in enumerate(units) if NAL_IDR in types(u.data))
    run = keyframe_run(units)
    assert len(run) >= 0.8 * len(units)
    decoder = av.CodecContext.create("h264", "r")
    assert sum(len(decoder.decode(av.Packet(u.data))) for u in run) == len(run)
    stamps = [d["timestamp"]["sec"] * 10**9 + d["timestamp"]["nsec"] for d in docs]

    out = tmp_path / "cam.mp4"
    done = seapick("log", "export", str(mcap.parent), "--video", "cam", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert f"of {len(docs)} frames" in done.stdout and "320x240" in done.stdout
    with av.open(str(out)) as mp4:
        stream = mp4.streams.video[0]
        pts = [round(float(p.pts * stream.time_base) * 1e9) for p in mp4.demux(stream) if p.size]
    with av.open(str(out)) as mp4:
        pictures = sum(1 for _ in mp4.decode(video=0))
    assert len(pts) >= 0.95 * len(docs) and pictures == len(pts)
    # the logged stamps, from the first keyframe's (within a 90 kHz tick)
    expected = [s - stamps[first] for s in stamps[first:]]
    assert max(abs(a - b) for a, b in zip(sorted(pts), expected, strict=True)) < 20_000


def test_export_video_says_what_is_missing(logged_dive, tmp_path):
    done = seapick(
        "log", "export", str(logged_dive["folder"]), "--video", "top", "-o", str(tmp_path / "x.mp4")
    )
    assert done.returncode == 2 and "no H.264 video of camera 'top'" in done.stderr
    assert "seapick log frames" in done.stderr
    done = seapick("log", "export", str(logged_dive["folder"]), "--video", "top")
    assert done.returncode == 2 and "go together" in done.stderr
