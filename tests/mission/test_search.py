"""Search patterns: lawnmower coverage over a patch, timed legs without a DVL."""

import math

import numpy as np
import pytest

from services.sequencer.search import Area, lawnmower, path_length_m, swath_m, timed_legs


def test_lawnmower_covers_the_patch_with_swaths():
    area = Area(10.0, 10.0)
    spacing = 1.0
    wp = lawnmower(area, spacing)
    assert wp.shape == (20, 2)
    lanes = wp[::2, 1]
    assert np.allclose(np.diff(lanes), spacing)  # equally spaced lanes
    assert lanes.min() - spacing / 2 == pytest.approx(
        -5.0
    ) and lanes.max() + spacing / 2 == pytest.approx(5.0)
    assert np.allclose(np.abs(wp[:, 0]), 5.0)  # lanes run edge to edge
    # boustrophedon: each lane reverses the previous one
    assert all(wp[2 * k, 0] == -wp[2 * k + 1, 0] for k in range(10))
    assert all(wp[2 * k + 1, 0] == wp[2 * k + 2, 0] for k in range(9))
    assert path_length_m(wp) == pytest.approx(10 * 10 + 9 * 1.0)


def test_lawnmower_starts_at_the_corner_nearest_the_vehicle():
    area = Area(10.0, 6.0, center_ned_m=(20.0, -5.0))
    wp = lawnmower(area, 2.0, start_ned_m=(26.0, -9.0))
    assert math.dist(wp[0], (25.0, -7.0)) < 1e-9


def test_rotated_area_and_contains():
    area = Area(10.0, 2.0, heading_rad=math.pi / 2)  # length along east
    wp = lawnmower(area, 1.0)
    assert np.allclose(np.abs(wp[:, 1]), 5.0)
    assert area.contains(0.0, 4.9) and not area.contains(1.5, 0.0)
    assert area.contains(1.2, 0.0, margin_m=0.5)


@pytest.mark.parametrize(
    "bad",
    [
        dict(length_m=0.0, width_m=1.0),
        dict(length_m=float("nan"), width_m=1.0),
        dict(length_m=5.0, width_m=-1.0),
    ],
)
def test_bad_areas_are_refused(bad):
    with pytest.raises(ValueError, match="area"):
        Area(**bad)


def test_swath_and_timed_legs():
    assert swath_m(0.6, math.radians(90)) == pytest.approx(1.2)
    wp = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1.0]])
    legs = timed_legs(wp, 0.5)
    assert [round(leg.duration_s, 6) for leg in legs] == [20.0, 2.0]
    assert legs[0].heading_rad == pytest.approx(0.0) and legs[1].heading_rad == pytest.approx(
        math.pi / 2
    )
    with pytest.raises(ValueError, match="speed"):
        timed_legs(wp, 0.0)
