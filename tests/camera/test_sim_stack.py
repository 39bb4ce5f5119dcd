"""The simulated cameras behind the camera service, launched like the sim stack: the service
passes the simulator's JPEGs and calibration through; both cameras run faster than real time."""

from __future__ import annotations

import subprocess
import sys
import time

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


@pytest.fixture
def stack(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    path = tmp_path / "sim.toml"
    path.write_text(LAUNCH.format(speed=SPEED, endpoint=endpoint))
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
    t0, n0 = time.monotonic(), len(images)
    time.sleep(3.0)
    wall_fps = (len(images) - n0) / (time.monotonic() - t0)
    assert wall_fps > 0.5 * 5 * SPEED, f"top camera at {wall_fps:.1f} frames per wall second"
