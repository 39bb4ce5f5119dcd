"""The pinhole model and mounts the renderer, the camera service and perception share."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.frames import DEFAULT_MOUNTS, body_to_ned
from shared.messages.camera import focal_length_px, optical_to_body, pinhole_calibration
from sim.camera.geometry import CameraRig, VehiclePose, View, pose_framing


def test_pinhole_calibration_is_centred_and_has_the_asked_field_of_view():
    cal = pinhole_calibration(640, 480, math.radians(80), "camera_top")
    f = cal.K[0]
    assert [f, 0.0, 319.5, 0.0, f, 239.5, 0.0, 0.0, 1.0] == cal.K
    assert 2 * math.degrees(math.atan(320 / f)) == pytest.approx(80.0)
    assert cal.P[:3] == [f, 0.0, 319.5] and cal.D == [0.0] * 5 and cal.frame_id == "camera_top"


@pytest.mark.parametrize("width, hfov", [(0, 1.0), (640, 0.0), (640, math.pi)])
def test_impossible_lenses_are_refused(width, hfov):
    with pytest.raises(ValueError):
        focal_length_px(width, hfov)


def test_the_top_camera_looks_down_with_forward_at_the_top_of_the_image():
    r = optical_to_body(DEFAULT_MOUNTS.camera_top_pitch_rad)
    assert np.allclose(r @ [0, 0, 1], [0, 0, 1])  # view = body down
    assert np.allclose(r @ [0, -1, 0], [1, 0, 0])  # image up = forward
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0])  # image right = starboard
    assert np.isclose(np.linalg.det(r), 1.0)


def test_the_side_camera_looks_forward_and_thirty_degrees_down():
    view = optical_to_body(DEFAULT_MOUNTS.camera_side_pitch_rad) @ [0, 0, 1]
    assert np.allclose(view, [math.cos(math.pi / 6), 0, math.sin(math.pi / 6)])


def test_a_seabed_point_projects_the_same_through_the_homography_and_directly():
    rig = CameraRig.of("side", 640, 480, math.radians(95))
    pose = VehiclePose(
        north_m=1.0, east_m=-2.0, depth_m=9.3, roll_rad=0.05, pitch_rad=-0.04, yaw_rad=2.0
    )
    v = View(rig, pose)
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = np.array([rng.uniform(-2, 4), rng.uniform(-5, 1), 10.0])
        cam = v.ned_to_camera(p)
        if cam[2] <= 0.1:
            continue
        h = v.plane_homography(10.0) @ [p[0], p[1], 1.0]
        assert np.allclose(h[:2] / h[2], rig.project(cam), atol=1e-6)


def test_the_camera_sits_at_its_mount():
    rig = CameraRig.of("top", 640, 480, math.radians(80))
    pose = VehiclePose(north_m=3.0, east_m=4.0, depth_m=9.0, yaw_rad=0.7)
    expected = body_to_ned(np.array(DEFAULT_MOUNTS.camera_top_m), (3.0, 4.0, 9.0), 0.0, 0.0, 0.7)
    assert np.allclose(View(rig, pose).position_ned, expected)


@pytest.mark.parametrize("name", ["top", "side"])
def test_pose_framing_puts_the_point_on_the_principal_point(name):
    rig = CameraRig.of(name, 640, 480, math.radians(80))
    pose = pose_framing(rig, 2.0, -1.0, 10.0, altitude_m=0.6, yaw_rad=1.1)
    uv = rig.project(View(rig, pose).ned_to_camera(np.array([2.0, -1.0, 10.0])))
    assert np.allclose(uv, [319.5, 239.5], atol=1e-6)
    assert pose.depth_m == pytest.approx(9.4)


def test_unknown_camera_names_are_refused():
    with pytest.raises(ValueError, match="unknown camera 'bow'"):
        CameraRig.of("bow", 640, 480, 1.0)
