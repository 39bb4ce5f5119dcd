"""The simulated cameras behind the camera service, launched like the sim stack: the service
passes the simulator's JPEGs and calibration through; both cameras run faster than real time."""

from __future__ import annotations

import contextlib
import subprocess
import sys

import pytest

from shared.messages import CameraCalibration, CompressedImage, Health
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH, topic
from tests.conftest import REPO
from tests.foundation.stack import stop, wait_for

SPEED = 4.0  # tests/bench/camera.py measures the 10x case

LAUNCH = """
[launch]
vehicle = "rov1"
simulation = true
speed = {speed}

[zenoh]
listen = ["{endpoint}"]

[sim.clock]

[sim.camera_top]
component = "camera"
name = "top"
world_seed = 4

[sim.camera_side]
component = "camera"
name = "side"
fps = 2.0
world_seed = 4

[services.camera_top]
component = "camera"
name = "top"

[services.camera_side]
component = "camera"
name = "side"
width = 320
height = 240
"""


@contextlib.contextmanager
def launched(tmp_path, text: str):
    """``seapick launch`` of a launch file (``{endpoint}`` filled in) and a bus on it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    path = tmp_path / "sim.toml"
    path.write_text(text.format(endpoint=endpoint))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "launch",
            str(path),
            "--no-table",
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    from shared.bus import Bus, ZenohSettings

    bus = Bus.open("rov1", "observer", ZenohSettings(connect=(endpoint,)))
    try:
        yield bus, tmp_path / "logs"
    finally:
        bus.close()
        stop(proc, timeout=15)


@pytest.fixture
def stack(tmp_path):
    with launched(tmp_path, LAUNCH.replace("{speed}", str(SPEED))) as out:
        yield out


def test_the_service_passes_the_simulator_through(stack):
    bus, logs = stack
    sim: dict[int, CompressedImage] = {}
    images: list[CompressedImage] = []
    cals: dict[str, CameraCalibration] = {}
    health: dict[str, Health] = {}
    bus.subscribe(
        topic("sim/camera/{camera}/frame"), lambda m: sim.__setitem__(m.stamp_ns, m), camera="top"
    )
    bus.subscribe(topic("camera/{camera}/image"), images.append, camera="top")
    bus.subscribe(
        topic("sim/camera/{camera}/calibration"),
        lambda m, k: cals.__setitem__("sim." + k.split("/")[4], m),
        with_key=True,
    )
    bus.subscribe(
        topic("camera/{camera}/calibration"),
        lambda m, k: cals.__setitem__(k.split("/")[3], m),
        with_key=True,
    )
    bus.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    wait_for(
        lambda: len(images) > 20 and {"top", "side", "sim.top", "sim.side"} <= set(cals),
        60,
        what="images and calibrations of both cameras",
    )
    matched = [m for m in images if m.stamp_ns in sim]
    assert len(matched) > 10
    assert all(m.data == sim[m.stamp_ns].data for m in matched)  # the same JPEG, untouched
    assert cals["top"].K == cals["sim.top"].K and cals["top"].frame_id == "camera_top"
    assert cals["side"].K[0] * 2 == pytest.approx(cals["sim.side"].K[0])  # resized to 320 x 240
    # both cameras at their sim-time rates while the clock runs faster than real time
    wait_for(
        lambda: (
            health.get("camera_top")
            and health.get("camera_side")
            and health["camera_top"].figures.get("fps", 0) > 3.5
            and health["camera_side"].figures.get("fps", 0) > 1.4
        ),
        30,
        what="camera rates",
    )
    # (frames per wall second depend on the machine: tests/bench/camera.py measures them)


H264_LAUNCH = """
[launch]
vehicle = "rov1"
simulation = true
speed = 2.0

[zenoh]
listen = ["{endpoint}"]

[sim.clock]

[sim.camera_top]
component = "camera"
name = "top"
width = 320
height = 240
fps = 5.0
codec = "h264"
keyframe_s = 1.0
world_seed = 4

[services.camera_top]
component = "camera"
name = "top"
"""


def test_the_simulator_sends_h264_and_perception_still_gets_pixels(tmp_path):
    import av

    from shared.messages import CompressedVideo
    from shared.video.annexb import NAL_SPS, types
    from tests.camera.media import keyframe_run

    with launched(tmp_path, H264_LAUNCH) as (bus, _):
        sim: dict[int, CompressedVideo] = {}
        videos: list[CompressedVideo] = []
        images: list[CompressedImage] = []
        bus.subscribe(
            topic("sim/camera/{camera}/video"),
            lambda m: sim.__setitem__(m.stamp_ns, m),
            camera="top",
        )
        bus.subscribe(topic("camera/{camera}/video"), videos.append, camera="top")
        bus.subscribe(topic("camera/{camera}/image"), images.append, camera="top")
        wait_for(lambda: len(videos) > 25 and len(images) > 5, 90, what="video and images")
        matched = [m for m in videos if m.stamp_ns in sim]
        assert len(matched) > 20 and all(m.data == sim[m.stamp_ns].data for m in matched)
        run = keyframe_run(videos)  # (video is DROP: a loaded machine may lose a unit)
        assert len(run) >= 10 and NAL_SPS in types(run[0].data)
        decoder = av.CodecContext.create("h264", "r")
        pictures = [f for m in run for f in decoder.decode(av.Packet(m.data))]
        assert len(pictures) == len(run)  # frame by frame
        assert (pictures[0].width, pictures[0].height) == (320, 240)
        # perception's pixels: JPEGs decoded from the video by the camera service
        assert images[-1].format == "jpeg" and images[-1].data[:2] == b"\xff\xd8"
        assert {m.stamp_ns for m in images} <= {m.stamp_ns for m in videos} | set(sim)
