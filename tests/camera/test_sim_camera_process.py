"""sim.camera as a real process on the sim clock: frames of the truth it is fed, its
calibration, the world state, and bad input that leaves it rendering."""

from __future__ import annotations

import math
import threading
import time

import cv2
import numpy as np
import pytest

from shared.messages import (
    AnimalState,
    CameraCalibration,
    CompressedImage,
    Health,
    SimVehicleTruth,
    WorldState,
)
from shared.messages.camera import pinhole_calibration
from shared.topics import HEALTH, topic
from sim.camera.geometry import CameraRig, pose_framing
from sim.camera.parts import ArmView
from sim.camera.renderer import Renderer
from sim.camera.truth import visible_animals
from sim.world import generate
from tests.foundation.stack import spawn_component, stop, wait_for

SEED = 3
FRAME = topic("sim/camera/{camera}/frame")
CAL = topic("sim/camera/{camera}/calibration")
TRUTH = topic("sim/vehicle/truth")
STATE = topic("sim/world/state")


def truth_of(pose) -> SimVehicleTruth:
    return SimVehicleTruth(
        position_ned_m=(pose.north_m, pose.east_m, pose.depth_m),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
        yaw_rad=pose.yaw_rad,
        depth_m=pose.depth_m,
        seabed_depth_m=pose.seabed_depth_m,
        altitude_m=pose.seabed_depth_m - pose.depth_m,
    )


@pytest.fixture
def sim_camera(router, child_env, bus_factory):
    obs = bus_factory("observer")
    # at 2x the frames come 10 per wall second, five times slower than the test feeds truths: a
    # loaded machine slows the feeder, never below the frame rate (a frame shows a new truth)
    clock = spawn_component("sim.clock", "sim.clock", router, child_env, {"rate_hz": 100}, speed=2)
    cam = spawn_component(
        "sim.camera",
        "sim.camera_top",
        router,
        child_env,
        {"name": "top", "world_seed": SEED, "fps": 5.0},
        sim_time=True,
        speed=2,
    )
    stopping = threading.Event()
    pose = {"truth": None}

    def feed() -> None:  # the vehicle's truth at ~50 Hz of wall time, like sim.vehicle
        while not stopping.is_set():
            if pose["truth"] is not None:
                obs.publish(TRUTH, pose["truth"])
            time.sleep(0.02)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        yield obs, pose, cam
    finally:
        stopping.set()
        feeder.join(1)
        out = stop(cam)
        stop(clock)
        assert "Traceback" not in out, out


def test_frames_show_the_pose_they_are_fed(sim_camera):
    obs, pose, _ = sim_camera
    world = generate({"world_seed": SEED})
    rig = CameraRig.of("top", 640, 480, math.radians(80))
    target = world.animals[0]
    framing = pose_framing(rig, target.north_m, target.east_m, world.depth_m, 0.5, 0.2)
    pose["truth"] = truth_of(framing)
    frames: list[CompressedImage] = []
    cals: list[CameraCalibration] = []
    obs.subscribe(FRAME, frames.append, camera="top")
    obs.subscribe(CAL, cals.append, camera="top")
    wait_for(lambda: len(frames) > 25 and cals, 30, what="frames and a calibration")
    seqs = [f.sequence for f in frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    sim_dt = np.diff([f.stamp_ns for f in frames[1:]]) / 1e9
    # 5 fps in sim time: a late frame is skipped (a loaded machine skips some), never doubled;
    # a frame is stamped with the truth it draws, so two frames drawn before the test's feeder
    # sent another truth share a stamp (never go back)
    assert 0.17 < float(np.median(sim_dt)) < 0.45 and sim_dt.min() >= 0.0
    assert np.mean(sim_dt > 0.02) > 0.8
    assert cals[-1].K == pinhole_calibration(640, 480, math.radians(80), "camera_top").K
    last = frames[-1]
    assert last.frame_id == "camera_top" and last.format == "jpeg"
    img = cv2.imdecode(np.frombuffer(last.data, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (480, 640, 3)
    # the same scene rendered here: the process renders the truth it was sent, deterministically
    local = Renderer(world, rig).render(framing, None, ArmView.rest(), last.sequence)
    assert np.abs(img.astype(int) - local).mean() < 4.0
    box = visible_animals(world, rig, framing)[0]
    assert box.id == target.id


def test_world_state_and_bad_input(sim_camera):
    obs, pose, cam = sim_camera
    world = generate({"world_seed": SEED})
    rig = CameraRig.of("top", 640, 480, math.radians(80))
    target = world.animals[0]
    framing = pose_framing(rig, target.north_m, target.east_m, world.depth_m, 0.5, 0.0)
    pose["truth"] = truth_of(framing)
    frames: list[CompressedImage] = []
    health: dict[str, Health] = {}
    obs.subscribe(FRAME, frames.append, camera="top")
    obs.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    wait_for(lambda: len(frames) > 3, 30, what="frames")
    x0, y0, x1, y1 = visible_animals(world, rig, framing)[0].bbox_px

    def patch_of(frame: CompressedImage) -> float:
        img = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_GRAYSCALE)
        return float(img[y0:y1, x0:x1].mean())

    before = patch_of(frames[-1])
    # the animal goes into the basket: its spot shows sand
    state = WorldState(seed=SEED, animals=[AnimalState(id=target.id, place="basket")])
    for _ in range(3):
        obs.publish(STATE, state)
        time.sleep(0.05)
    n = len(frames)
    wait_for(lambda: len(frames) > n + 5, 20, what="frames after the state")
    assert abs(patch_of(frames[-1]) - before) > 8
    # garbage, a state of another world, a truth that is not finite: counted, never fatal
    obs.session.put(obs.key(TRUTH), b'{"position_ned_m": "x"}')
    obs.publish(STATE, WorldState(seed=SEED + 1))
    wait_for(
        lambda: (
            "sim.camera_top" in health
            and health["sim.camera_top"].counters.get("bus.dropped", 0) >= 1
            and health["sim.camera_top"].counters.get("bad_world state", 0) >= 1
        ),
        20,
        what="bad input counted in health",
    )
    n = len(frames)
    wait_for(lambda: len(frames) > n + 3, 20, what="frames after bad input")
    assert cam.poll() is None
