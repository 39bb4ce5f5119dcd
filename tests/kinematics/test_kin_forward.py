import math

import numpy as np
import pytest

from shared.kinematics import arc_parameters, backbone, forward, joints
from shared.kinematics.forward import bending_transform, check_lengths, frames

from .conftest import reachable_points


def test_straight_arm(geometry):
    tip = forward((0.1, 0.1, 0.1, 0.08), geometry)
    np.testing.assert_allclose(tip, [0.0, 0.0, -0.28], atol=1e-15)
    theta, _phi, centre = arc_parameters([0.1, 0.1, 0.1, 0.08], geometry)
    assert theta == 0.0 and centre == pytest.approx(0.1)


def test_eq1_to_3_match_the_paper_formulas(geometry):
    _p, lengths = reachable_points(geometry, 200, seed=3)
    theta, phi, centre = arc_parameters(lengths, geometry)
    l1, l2, l3 = lengths[:, 0], lengths[:, 1], lengths[:, 2]
    root = np.sqrt(l1**2 + l2**2 + l3**2 - l1 * l2 - l1 * l3 - l2 * l3)
    d = geometry.chamber_offset_m
    np.testing.assert_allclose(theta, 2 * root / (3 * d), rtol=1e-6, atol=1e-7)  # Eq. 3
    kappa = 2 * root / ((l1 + l2 + l3) * d)  # Eq. 1
    np.testing.assert_allclose(theta / centre, kappa, rtol=1e-6, atol=1e-6)
    # Eq. 2 up to the quadrant, which atan2 fixes
    np.testing.assert_allclose(
        np.tan(phi), (l2 + l3 - 2 * l1) / (math.sqrt(3) * (l2 - l3)), rtol=1e-6, atol=1e-9
    )


def test_bending_towards_the_short_chamber(geometry):
    # chamber 1 (90 deg) at its initial length, 2 and 3 longer: the arm bends towards +y
    tip = forward((0.1, 0.12, 0.12, 0.08), geometry)
    assert tip[1] > 0.05 and abs(tip[0]) < 1e-12 and tip[2] < 0
    _t, phi, _c = arc_parameters((0.1, 0.12, 0.12, 0.08), geometry)
    assert phi == pytest.approx(math.pi / 2)


def test_closed_form_equals_eq7_to_10_matrices(geometry):
    _p, lengths = reachable_points(geometry, 300, seed=4)
    f = frames(lengths, geometry)
    np.testing.assert_allclose(f[:, 4, :3, 3], forward(lengths, geometry), atol=1e-15)
    # opposite bending: the end of segment 2 is parallel to the mount (alpha = 0, gripper down)
    np.testing.assert_allclose(f[:, 2, :3, :3], np.broadcast_to(np.eye(3), (300, 3, 3)), atol=1e-14)
    # the two segments contribute equally (Eq. 13: x/2 per segment)
    np.testing.assert_allclose(f[:, 2, :3, 3], 2 * f[:, 1, :3, 3], atol=1e-15)


def test_eq8_is_a_rigid_transform():
    T = bending_transform(np.array([0.3, 1.2]), np.array([0.5, 4.0]), np.array([0.1, 0.12]))
    for m in T:
        R = m[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)
    straight = bending_transform(0.0, 1.0, 0.1)
    np.testing.assert_allclose(straight[:3, 3], [0, 0, -0.1])


def test_scalar_and_batch_paths_agree(geometry):
    _p, lengths = reachable_points(geometry, 50, seed=5)
    batch = forward(lengths, geometry)
    for row, tip in zip(lengths, batch, strict=True):
        np.testing.assert_allclose(forward(row, geometry), tip, atol=1e-16)
        np.testing.assert_allclose(forward(tuple(row), geometry), tip, atol=1e-16)
    assert forward(lengths.reshape(5, 10, 4), geometry).shape == (5, 10, 3)


def test_backbone_and_joints(geometry):
    _p, lengths = reachable_points(geometry, 7, seed=6)
    pts = backbone(lengths, geometry, points_per_segment=10)
    assert pts.shape == (7, 23, 3)
    np.testing.assert_allclose(pts[:, 0], 0.0)
    np.testing.assert_allclose(pts[:, -2], forward(lengths, geometry), atol=1e-15)
    j = joints(lengths, geometry)
    np.testing.assert_allclose(pts[:, 10], j[:, 1], atol=1e-15)
    np.testing.assert_allclose(
        j[:, 4] - j[:, 3], [[0, 0, -geometry.gripper_length_m]] * 7, atol=1e-14
    )
    # the backbone is a curve of the right length: two arcs of L, l_e and the gripper
    seg = np.linalg.norm(np.diff(backbone(lengths, geometry, 400), axis=1), axis=2).sum(axis=1)
    _t, _phi, centre = arc_parameters(lengths, geometry)
    np.testing.assert_allclose(
        seg, 2 * centre + lengths[:, 3] + geometry.gripper_length_m, rtol=1e-5
    )


def test_bad_lengths(geometry):
    with pytest.raises(ValueError, match="shape"):
        forward([0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="positive"):
        forward([0.1, 0.1, -0.1, 0.1])
    with pytest.raises(ValueError, match="finite"):
        forward(np.array([[0.1, np.nan, 0.1, 0.1]]))
    assert check_lengths([0.1, 0.1, 0.1, 0.1], geometry) == []
    problems = check_lengths([0.1, 0.2, 0.1, 0.2], geometry)
    assert any("strain" in p for p in problems) and any("elongation" in p for p in problems)
