import math

import numpy as np
import pytest

from shared.kinematics import CHAMBER_ANGLES_RAD, DEFAULT_GEOMETRY, ArmGeometry


def test_default_is_the_paper_prototype(geometry):
    assert geometry == DEFAULT_GEOMETRY
    assert geometry.diameter_m == pytest.approx(0.034)
    assert geometry.chamber_offset_m == pytest.approx(0.017)  # surface lengths: d = radius
    mid = 2 * geometry.bending_length_m + 0.5 * (
        geometry.elongation_min_m + geometry.elongation_max_m
    )
    assert mid == pytest.approx(0.300)  # the 300 mm soft arm, at mid-stroke
    # the Fig. 8 line crosses the axis 282.5 mm below the mount: the rest length must be shorter
    assert geometry.rest_length_m < 0.2825
    assert geometry.gripper_length_m == pytest.approx(0.060)  # 360 mm manipulator


def test_chamber_angles_are_eq12():
    assert [round(math.degrees(a)) for a in CHAMBER_ANGLES_RAD] == [90, 210, 330]


def test_bend_limit_is_strain_or_angle(geometry):
    phi = np.radians([90.0, 120.0, 150.0])  # on chamber 1, 30 deg off, between two chambers
    lim = geometry.bend_limit_rad(phi)
    # strain-limited: d theta (c_k - c_min) = strain * l0, spread 1.5 on a chamber, sqrt(3) at 30 deg
    spread = np.array([1.5, math.sqrt(3), 1.5])
    expected = np.minimum(geometry.max_bending_rad, 0.6 * 0.1 / (0.017 * spread))
    np.testing.assert_allclose(lim, expected)
    assert lim[1] < lim[0] <= geometry.max_bending_rad


@pytest.mark.parametrize(
    "kw, word",
    [
        ({"bending_length_m": -0.1}, "bending_length_m"),
        ({"elongation_max_m": 0.05}, "elongation_max_m"),
        ({"max_bending_rad": 4.0}, "max_bending_rad"),
        ({"max_chamber_strain": 0.0}, "max_chamber_strain"),
        ({"max_bending_rad": math.pi, "chamber_offset_m": 0.001}, "monotone branch"),
        ({"tool_offset_m": float("nan")}, "tool_offset_m"),
    ],
)
def test_invalid_geometry(kw, word):
    with pytest.raises(ValueError, match=word):
        ArmGeometry(**kw)


def test_dict_round_trip(geometry):
    g2 = ArmGeometry.from_dict(geometry.to_dict())
    assert g2 == geometry
    with pytest.raises(ValueError, match="unknown"):
        ArmGeometry.from_dict({"length": 1.0})
    assert geometry.replace(tool_offset_m=0.06).rest_length_m == pytest.approx(
        geometry.rest_length_m + 0.06
    )
