"""The perception service as a real process on a real Zenoh router: rendered frames in,
placed targets out; bad frames are counted and survived."""

import math
import threading
import time

import pytest

from shared.bus import CommandRejected
from shared.messages import (
    ArmState,
    CompressedImage,
    GraspVerdict,
    Health,
    JudgeGrasp,
    Targets,
    Time,
    VehicleTelemetry,
)
from shared.messages.camera import pinhole_calibration
from shared.topics import HEALTH, topic
from sim.camera.geometry import CameraRig, VehiclePose
from sim.camera.renderer import Renderer, encode_jpeg
from sim.world import generate
from tests.foundation.stack import spawn_component, stop, wait_for
from tests.perception.dataset import WORLD, parked_arm

ALT = 0.4


def test_frames_become_targets_placed_in_ned(router, child_env, bus_factory):
    world = generate({**WORLD, "world_seed": 21})
    animal = world.animals[0]
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    arm_view, backbone = parked_arm()
    depth = world.depth_m - 0.15 - ALT
    n, e = animal.north_m - 0.25, animal.east_m + 0.03  # the animal ahead of the camera
    img = Renderer(world, rig).render(VehiclePose(north_m=n, east_m=e, depth_m=depth), arm=arm_view)
    jpeg = encode_jpeg(img)

    bus = bus_factory("feeder")
    targets: list[Targets] = []
    health: dict[str, Health] = {}
    bus.subscribe(topic("perception/targets"), targets.append)
    bus.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    proc = spawn_component("services.perception", "perception", router, child_env)
    try:
        cal = pinhole_calibration(320, 240, math.radians(80), "camera_top")
        seq = 0

        def feed(data=jpeg):
            nonlocal seq
            stamp = time.time_ns()
            bus.publish(
                topic("vehicle/telemetry"),
                VehicleTelemetry(
                    stamp_ns=stamp,
                    link="connected",
                    depth_m=depth,
                    altitude_m=ALT,
                    altitude_valid=True,
                    seabed_depth_m=depth + ALT,
                    attitude_valid=True,
                    local_position_valid=True,
                    position_ned_m=(n, e, depth),
                    heading_rad=0.0,
                ),
            )
            bus.publish(
                topic("manipulator/state"), ArmState(backbone_m=backbone.tolist(), link="connected")
            )
            bus.publish(topic("camera/{camera}/calibration"), cal, camera="top")
            bus.publish(
                topic("camera/{camera}/image"),
                CompressedImage(
                    timestamp=Time.from_ns(stamp),
                    frame_id="camera_top",
                    data=data,
                    format="jpeg",
                    sequence=seq,
                ),
                camera="top",
            )
            seq += 1

        # a frame that came before perception heard any telemetry is detected but not placed
        def with_pose(t: Targets) -> bool:
            return bool(t.detections) and t.altitude_m is not None

        def placed():
            feed()
            return any(with_pose(t) for t in targets)

        wait_for(placed, 30, interval=0.2, what="targets with detections")
        msg = next(t for t in targets if with_pose(t))
        assert msg.camera == "top" and msg.altitude_m == ALT and msg.detector == "colour"
        det = min(
            msg.detections,
            key=lambda d: math.dist(d.position_ned_m[:2], (animal.north_m, animal.east_m)),
        )
        assert det.species == animal.species
        assert math.dist(det.position_ned_m[:2], (animal.north_m, animal.east_m)) < 0.03
        assert abs(det.position_ned_m[2] - world.depth_m) < 0.02  # on the seabed
        assert abs(det.position_arm_m[2] + ALT) < 0.02  # the seabed under the arm mount
        assert 0.5 * animal.length_m < det.size_m < 1.6 * animal.length_m
        # the animal keeps its track id from frame to frame
        n_before = len(targets)
        wait_for(lambda: (feed(), len(targets) > n_before + 2)[1], 15, interval=0.2, what="frames")
        ids = {
            d.track_id
            for t in targets[n_before:]
            for d in t.detections
            if math.dist(d.position_ned_m[:2], (animal.north_m, animal.east_m)) < 0.05
        }
        assert ids == {det.track_id} and det.track_id is not None
        # a grasp judged in its three steps: nothing changed in the gripper, the animal still
        # lies at the spot: missed (published on perception/grasp)
        verdicts: list[GraspVerdict] = []
        bus.subscribe(topic("perception/grasp"), verdicts.append)

        def ask(**fields):
            out: dict = {}
            req = JudgeGrasp(after_ns=time.time_ns(), timeout_s=20.0, **fields)
            judge = topic("perception/cmd/judge_grasp")
            th = threading.Thread(target=lambda: out.setdefault("r", bus.request(judge, req, 25)))
            th.start()
            while th.is_alive():
                feed()
                time.sleep(0.2)
            return out.get("r")

        ref = ask(step="reference", frames=2)
        assert ref.verdict == "unknown" and ref.frames == 2 and "learned" in ref.detail
        look = ask(step="gripper", track_id=det.track_id, frames=2)
        assert look.verdict == "unknown" and look.view_change < 5
        spot = ask(
            step="spot",
            track_id=det.track_id,
            species=animal.species,
            spot_ned_m=(animal.north_m, animal.east_m),
            frames=8,
        )
        assert spot.verdict == "missed" and spot.spot_seen >= 2 and spot.track_id == det.track_id
        wait_for(lambda: verdicts, 10, what="the verdict on perception/grasp")
        assert verdicts[0].verdict == "missed"
        with pytest.raises(CommandRejected, match="needs spot_ned_m"):
            bus.request(topic("perception/cmd/judge_grasp"), JudgeGrasp(step="spot"), 10)
        # a frame that is not a JPEG is counted and survived
        feed(b"not a jpeg")
        wait_for(
            lambda: (
                health.get("perception") and health["perception"].counters.get("bad_frames", 0) >= 1
            ),
            15,
            what="a bad frame counted",
        )
        assert "not a decodable jpeg image" in health["perception"].last_error
        n_before = len(targets)
        wait_for(
            lambda: (feed(), len(targets) > n_before)[1],
            15,
            interval=0.2,
            what="targets after the bad frame",
        )
        assert proc.poll() is None
    finally:
        stop(proc)
