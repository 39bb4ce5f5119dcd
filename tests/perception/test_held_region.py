"""What the closed gripper holds is not an animal on the seabed (perception drops it)."""

import math

import numpy as np

from services.perception.localise import CameraModel, pixel_of_body_point
from services.perception.selfmask import SelfMask
from services.perception.service import _touches
from shared.frames import DEFAULT_MOUNTS
from sim.camera.geometry import CameraRig
from tests.perception.dataset import parked_arm


def test_the_held_region_covers_the_parked_gripper_and_not_the_spot_under_the_arm():
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    sm = SelfMask(rig.K, 320, 240)
    _, backbone = parked_arm()
    u, v, r = sm.held_region(backbone)
    assert 0 <= u < 320 and 0 <= v < 240 and r > 20  # near the camera: big in the image
    # a box around the held point touches it; an animal on the seabed under the arm's mount
    # (where the next target lies, 0.33 m below the rangefinder) does not
    assert _touches((int(u) - 5, int(v) - 5, 10, 10), (u, v, r))
    cam = CameraModel.top(rig.K, 320, 240)
    mount = DEFAULT_MOUNTS.arm_mount_m
    below = np.array([[mount[0], mount[1], DEFAULT_MOUNTS.rangefinder_m[2] + 0.33]])
    su, sv = pixel_of_body_point(cam, below)[0]
    half = 30  # a 10 cm animal at the pick altitude
    assert not _touches((int(su) - half, int(sv) - half, 2 * half, 2 * half), (u, v, r))
    assert not _touches((0, 0, 5, 5), None)
