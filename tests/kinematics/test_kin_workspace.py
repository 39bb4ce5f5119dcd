import math

import numpy as np
import pytest

from shared.kinematics import reachable, sample_workspace, workspace_size
from shared.kinematics.trajectory import (
    PAPER_ARC_END_M,
    PAPER_ARC_START_M,
    PAPER_LINE_END_M,
    PAPER_LINE_START_M,
    arc_points,
    line_points,
)
from shared.kinematics.workspace import PAPER_FIG7_DIAMETER_M, PAPER_FIG7_HEIGHT_M, path_margins


def test_size_is_a_plate_like_fig7(geometry):
    size = workspace_size(geometry)
    # Fig. 7: ~400 mm across; ours is 370-380 mm through the axis, 406 mm at twice the max radius
    assert 0.85 * PAPER_FIG7_DIAMETER_M < size.diameter_m < 1.1 * PAPER_FIG7_DIAMETER_M
    assert 0.85 * PAPER_FIG7_DIAMETER_M < 2 * size.radius_max_m < 1.1 * PAPER_FIG7_DIAMETER_M
    assert size.min_diameter_m <= size.diameter_m
    # wider than tall: a plate (ours is taller than the paper's ~100 mm; docs/kinematics.md)
    assert size.diameter_m > 1.5 * size.height_m
    assert PAPER_FIG7_HEIGHT_M < size.height_m < 0.25
    assert size.thickness_m == pytest.approx(geometry.elongation_max_m - geometry.elongation_min_m)
    assert (
        size.z_top_m < -0.1
        and size.z_bottom_m < -(2 * geometry.bending_length_m + geometry.elongation_max_m) + 1e-9
    )


def test_samples_are_reachable_and_span_the_size(geometry):
    pts = sample_workspace(geometry, n_phi=36, n_theta=10, n_elongation=3)
    assert pts.shape == (36 * 10 * 3, 3)
    assert reachable(pts, geometry).all()
    size = workspace_size(geometry)
    assert np.hypot(pts[:, 0], pts[:, 1]).max() <= size.radius_max_m + 1e-12
    assert pts[:, 2].max() <= size.z_top_m + 1e-12


@pytest.mark.parametrize(
    "name, pts",
    [
        ("line", line_points(PAPER_LINE_START_M, PAPER_LINE_END_M)),
        ("arc", arc_points(PAPER_ARC_START_M, PAPER_ARC_END_M)),
    ],
)
def test_fig8_paths_are_inside_with_margin(geometry, name, pts):
    assert reachable(pts, geometry).all(), name
    m = path_margins(pts, geometry)
    assert m["reachable"]
    assert m["elongation_min_margin_m"] > 0.005 and m["elongation_max_margin_m"] > 0.005
    assert m["bending_margin_rad"] > math.radians(30) and m["strain_margin"] > 0.2
