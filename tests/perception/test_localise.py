"""Pixel -> camera ray -> seabed plane -> base_link / arm_mount / ned, checked against the
simulated camera's own projection (sim/camera/geometry.py), an independent implementation."""

import math

import numpy as np
import pytest

from services.perception.localise import CameraModel, Pose, pixel_of_body_point, place_pixels
from shared.frames import DEFAULT_MOUNTS, arm_to_body, rot_zyx
from shared.messages.camera import intrinsics, pinhole_calibration
from sim.camera.geometry import CameraRig, VehiclePose, View

CAL = pinhole_calibration(640, 480, math.radians(90), "camera_top")
CAM = CameraModel.top(intrinsics(CAL), 640, 480)
RIG = CameraRig.of("top", 640, 480, math.radians(90))


@pytest.mark.parametrize(
    "roll,pitch,yaw", [(0.0, 0.0, 0.0), (0.05, -0.04, 1.2), (-0.08, 0.06, -2.5)]
)
@pytest.mark.parametrize("altitude", [0.33, 0.6, 1.5])
def test_seabed_points_round_trip_through_the_renderers_projection(roll, pitch, yaw, altitude):
    seabed = 10.0
    # the rangefinder (body z 0.15) measures along body z: the vehicle's depth for this range
    r = np.array(DEFAULT_MOUNTS.rangefinder_m)
    down = rot_zyx(roll, pitch, yaw)
    beam = down @ np.array([0.0, 0.0, 1.0])
    offset = (down @ r)[2]
    # depth + offset + range * beam_z = seabed
    depth = seabed - offset - altitude * beam[2]
    pose = VehiclePose(
        north_m=3.0, east_m=-2.0, depth_m=depth, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw
    )
    view = View(RIG, pose)
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [3.0 + rng.uniform(-0.3, 0.3, 20), -2.0 + rng.uniform(-0.3, 0.3, 20), np.full(20, seabed)]
    )
    cam = view.ned_to_camera(pts)
    keep = cam[:, 2] > 0.05
    pix = RIG.project(cam[keep])
    placed = place_pixels(CAM, pix, Pose(altitude, roll, pitch, yaw, (3.0, -2.0, depth)))
    assert np.abs(placed.ned_m - pts[keep]).max() < 1e-6
    # and the base_link / arm_mount points are the same points
    assert np.allclose(arm_to_body(placed.arm_m), placed.base_link_m)


def test_the_point_under_the_arm_and_the_inverse():
    alt = 0.33
    under_arm = np.array(
        [DEFAULT_MOUNTS.arm_mount_m[0], 0.0, DEFAULT_MOUNTS.rangefinder_m[2] + alt]
    )
    px = pixel_of_body_point(CAM, under_arm)
    assert (
        px[0, 0] == pytest.approx(319.5) and px[0, 1] > 300
    )  # below the image centre: behind the camera
    placed = place_pixels(CAM, px, Pose(alt))
    assert np.allclose(placed.base_link_m[0], under_arm)
    assert np.allclose(placed.arm_m[0], [0.0, 0.0, -alt])
    assert placed.ned_m is None


def test_rays_above_the_horizon_give_nan_and_bad_input_is_refused():
    side = CameraModel.top(CAM.k, 640, 480, (0.3, 0.0, 0.0), pitch_rad=0.0)  # looking forward
    placed = place_pixels(side, np.array([[320.0, 10.0], [320.0, 470.0]]), Pose(0.5))
    assert np.isnan(placed.base_link_m[0]).all() and np.isfinite(placed.base_link_m[1]).all()
    with pytest.raises(ValueError, match="altitude"):
        place_pixels(CAM, np.array([[1.0, 2.0]]), Pose(0.0))
    with pytest.raises(ValueError, match="intrinsics"):
        CameraModel.top(np.zeros((3, 3)), 640, 480)
