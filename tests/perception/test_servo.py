"""Perception's servo measurement (services/perception/servo.py) on frames the simulated top
camera renders: the arm's true tip drawn off its model, found by its fingers within a few mm."""

import math

import numpy as np
import pytest

from services.perception.localise import CameraModel
from services.perception.servo import find_tip, target_body
from shared.frames import DEFAULT_MOUNTS, body_to_arm
from shared.kinematics import DEFAULT_GEOMETRY, backbone, inverse
from shared.messages.mission import visible_height_m
from sim.camera.geometry import CameraRig, VehiclePose
from sim.camera.parts import ArmView
from sim.camera.renderer import Renderer
from sim.world import generate

ALT_M = 0.33  # the pick altitude (the rangefinder's)


@pytest.fixture(scope="module")
def scene():
    world = generate({"world_seed": 4, "patch_size_m": 4.0, "near_start": 6})
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    return world, rig, Renderer(world, rig), CameraModel.top(rig.K, 320, 240)


def _arm(point_body):
    return backbone(inverse(body_to_arm(np.asarray(point_body))), DEFAULT_GEOMETRY, 6)


def _tip_error(world, renderer, camera, a, offset, frame: int) -> float:
    """The measured tip's error (m) with the gripper ``offset`` from where the arm's model puts
    it, right over animal ``a`` at the pick altitude."""
    mount = DEFAULT_MOUNTS.arm_mount_m
    pose = VehiclePose(
        north_m=a.north_m - mount[0],
        east_m=a.east_m - mount[1],
        depth_m=world.depth_m - ALT_M - DEFAULT_MOUNTS.rangefinder_m[2],
        yaw_rad=0.0,
        seabed_depth_m=world.depth_m,
    )
    z = ALT_M + DEFAULT_MOUNTS.rangefinder_m[2] - visible_height_m(a.species, a.length_m)
    true = (mount[0] + offset[0], mount[1] + offset[1], z - 0.005)
    img = renderer.render(pose, None, ArmView.from_arm_frame(_arm(true), 1.0), frame)
    seen = find_tip(img, camera, _arm((mount[0], mount[1], z - 0.005)), 1.0)
    assert not isinstance(seen, str), seen
    return math.dist(seen.tip_body_m[:2], true[:2])


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.03, 0.0), (-0.02, 0.02), (0.0, -0.03)])
def test_the_tip_is_found_where_it_truly_is(scene, offset):
    world, rig, renderer, camera = scene
    for i, a in enumerate(world.animals[:4]):
        err = _tip_error(world, renderer, camera, a, offset, i)
        # within 2.5 mm when on target; a little short when far off (the loop closes it)
        assert err < 0.0025 + 0.2 * math.hypot(*offset), (a.species, offset, err)


def test_a_pink_orange_scallop_under_the_fingers_does_not_move_the_tip():
    # pink-orange scallops (tint > 0.6) pass the finger colour's red-over-blue and -green
    # differences; before the blue-over-red ratio they pulled the measured tip 5-22 mm towards
    # them, and the servo closed beside them (seed 1's dive missed one five times)
    world = generate({"world_seed": 1})
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    renderer, camera = Renderer(world, rig), CameraModel.top(rig.K, 320, 240)
    pink = [a for a in world.animals if a.species == "scallop" and a.tint > 0.6]
    assert len(pink) >= 3
    for a in pink:
        for offset in [(0.0, 0.0), (-0.01, 0.0), (0.0, -0.01), (0.02, 0.02)]:
            err = _tip_error(world, renderer, camera, a, offset, 0)
            assert err < 0.0025 + 0.2 * math.hypot(*offset), (a.id, a.tint, offset, err)


def test_no_gripper_in_view_is_said(scene):
    world, rig, renderer, camera = scene
    pose = VehiclePose(0.0, 0.0, world.depth_m - 0.5, 0.0, world.depth_m)
    img = renderer.render(pose, None, None, 0)
    bb = _arm((0.2, 0.0, 0.45))
    assert "not found" in find_tip(img, camera, bb, 1.0)


def test_the_target_is_seen_from_the_frames_pose():
    body = target_body((1.0, 2.0, 10.0), None, (0.8, 2.0, 9.5), 0.0, 0.0, 0.0)
    assert body == pytest.approx((0.2, 0.0, 0.5))
    assert target_body(None, (0.2, 0.1, 0.48), None, 0, 0, 0) == pytest.approx((0.2, 0.1, 0.48))
    assert target_body(None, None, (0, 0, 0), 0, 0, 0) is None
