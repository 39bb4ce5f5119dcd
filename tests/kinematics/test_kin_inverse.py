import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from shared.kinematics import (
    ArmGeometry,
    UnreachableError,
    forward,
    inverse,
    nearest_reachable,
    reachable,
    solve,
)
from shared.kinematics.workspace import arm_lengths

from .conftest import reachable_points

G = ArmGeometry()
G_TOOL = ArmGeometry(tool_offset_m=0.06)
unit = st.floats(0.0, 1.0, allow_nan=False)


def _point(g, phi, frac, le_frac):
    theta = frac * float(g.bend_limit_rad(phi))
    le = g.elongation_min_m + le_frac * (g.elongation_max_m - g.elongation_min_m)
    return forward(arm_lengths(theta, phi, le, g), g)


@settings(max_examples=400, deadline=None, database=None)
@given(phi=st.floats(0.0, 2 * math.pi), frac=unit, le_frac=unit, tool=st.booleans())
@example(phi=0.0, frac=0.0, le_frac=0.0, tool=False)  # on the axis, top
@example(phi=1.0, frac=0.0, le_frac=1.0, tool=False)  # on the axis, bottom
@example(phi=math.radians(120), frac=1.0, le_frac=1.0, tool=False)  # strain-limited rim
@example(phi=math.radians(90), frac=1.0, le_frac=0.0, tool=True)  # bend-limited rim
@example(phi=math.radians(30), frac=1e-12, le_frac=0.5, tool=False)  # sector boundary, near axis
def test_round_trip_whole_workspace(phi, frac, le_frac, tool):
    g = G_TOOL if tool else G
    p = _point(g, phi, frac, le_frac)
    lengths = inverse(p, g)
    assert np.all(np.isfinite(lengths))
    assert np.linalg.norm(forward(lengths, g) - p) <= 1e-9
    batch = inverse(p[None, :], g)[0]
    np.testing.assert_allclose(batch, lengths, rtol=0, atol=1e-15)


@settings(max_examples=300, deadline=None, database=None)
@given(
    x=st.floats(-0.25, 0.25),
    y=st.floats(-0.25, 0.25),
    z=st.floats(-0.40, -0.05),
)
def test_cartesian_targets_round_trip_or_raise(x, y, z):
    p = np.array([x, y, z])
    lengths, ok = inverse(p, G, return_mask=True)
    if ok:
        assert np.linalg.norm(forward(lengths, G) - p) <= 1e-9
    else:
        assert np.all(np.isnan(lengths))
        with pytest.raises(UnreachableError) as info:
            inverse(p, G)
        assert info.value.limit in ("bending angle", "chamber strain", "elongation range")
        assert reachable(info.value.nearest, G)


def test_batch_round_trip_and_shapes(geometry):
    pts, lengths = reachable_points(geometry, 20000, seed=1)
    out = inverse(pts, geometry)
    assert out.shape == (20000, 4)
    np.testing.assert_allclose(out, lengths, atol=1e-14)
    assert np.max(np.linalg.norm(forward(out, geometry) - pts, axis=1)) <= 1e-9
    assert inverse(pts.reshape(100, 200, 3), geometry).shape == (100, 200, 4)
    assert inverse(pts[:0], geometry).shape == (0, 4)
    assert inverse(pts.tolist()[:3], geometry).shape == (3, 4)


def test_one_chamber_stays_at_initial_length(geometry):
    pts, _l = reachable_points(geometry, 2000, seed=2)
    out = inverse(pts, geometry)
    assert np.all(out[:, :3].min(axis=1) == geometry.bending_length_m)


def _paper_literal(x, y, z, g):
    """Eq. 11-14 transcribed literally (atan2 for Eq. 11, Eq. 12 sectors, brentq on Eq. 12+13)."""
    d, l0 = g.chamber_offset_m, g.bending_length_m
    phi = math.atan2(y, x) % (2 * math.pi)
    if math.pi / 6 <= phi < 5 * math.pi / 6:
        off = -d * math.sin(phi)
    elif 5 * math.pi / 6 <= phi < 3 * math.pi / 2:
        off = d * math.cos(phi - math.pi / 6)
    else:
        off = -d * math.cos(phi + math.pi / 6)

    def r_of(theta):  # Eq. 12: l_init = theta (r + off)
        return l0 / theta - off

    if abs(math.cos(phi)) > 0.3:
        eq13 = lambda t: r_of(t) * math.cos(phi) * (1 - math.cos(t)) - x / 2  # noqa: E731
    else:  # Eq. 13 written for y where x / cos(phi) is ill-conditioned
        eq13 = lambda t: r_of(t) * math.sin(phi) * (1 - math.cos(t)) - y / 2  # noqa: E731
    theta = brentq(eq13, 1e-9, g.max_bending_rad, xtol=1e-15)
    r = r_of(theta)
    l1 = theta * (r - d * math.sin(phi))
    l2 = theta * (r + d * math.cos(phi - math.pi / 6))
    l3 = theta * (r - d * math.cos(phi + math.pi / 6))
    le = -2 * r * math.sin(theta) - z
    return np.array([l1, l2, l3, le])


def test_matches_a_literal_transcription_of_the_paper(geometry):
    pts, _l = reachable_points(geometry, 300, seed=7)
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > 1e-3]
    ours = inverse(pts, geometry)
    literal = np.array([_paper_literal(*p, geometry) for p in pts])
    np.testing.assert_allclose(ours, literal, atol=1e-9)


def test_axis_is_finite_and_continuous(geometry):
    z = -0.30
    on_axis = inverse((0.0, 0.0, z), geometry)
    l0 = geometry.bending_length_m
    np.testing.assert_array_equal(on_axis, [l0, l0, l0, -z - 2 * l0])
    for eps in [1e-3, 1e-6, 1e-9, 1e-12, 1e-200, 5e-324]:
        for a in np.linspace(0, 2 * math.pi, 13):
            p = (eps * math.cos(a), eps * math.sin(a), z)
            out = inverse(p, geometry)
            assert np.all(np.isfinite(out))
            assert np.max(np.abs(out - on_axis)) <= 1.0 * eps + 1e-16
            batch = inverse(np.array([p]), geometry)[0]
            assert np.max(np.abs(batch - out)) <= 1e-15
    s = solve((0.0, 0.0, z), geometry)
    assert s.theta_rad == 0.0 and s.radius_m == math.inf and math.isfinite(s.centre_length_m)


def test_paper_line_through_the_axis_is_smooth(geometry):
    from shared.kinematics.trajectory import PAPER_LINE_END_M, PAPER_LINE_START_M, line_points

    pts = line_points(PAPER_LINE_START_M, PAPER_LINE_END_M)
    mid = len(pts) // 2
    assert pts[mid, 0] == 0.0 and pts[mid, 1] == 0.0  # one sample exactly on the axis
    with np.errstate(all="raise"):  # no division by zero, no invalid operation
        out = inverse(pts, geometry)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out[mid, :3], geometry.bending_length_m)
    assert (
        np.max(np.abs(np.diff(out, axis=0))) < 1e-3
    )  # < 1 mm per 0.5 mm step, no jump at the axis


def test_sector_boundaries_are_continuous(geometry):
    rho, z = 0.1, -0.28
    for deg in (30.0, 150.0, 270.0):
        a = math.radians(deg)
        left = inverse((rho * math.cos(a - 1e-12), rho * math.sin(a - 1e-12), z), geometry)
        right = inverse((rho * math.cos(a + 1e-12), rho * math.sin(a + 1e-12), z), geometry)
        assert np.max(np.abs(left - right)) < 1e-11
        # on a boundary two chambers are at their initial length
        assert np.sum(np.isclose(left[:3], geometry.bending_length_m, atol=1e-11)) == 2


@pytest.mark.parametrize(
    "point, limit, word",
    [
        ((0.30, 0.0, -0.20), "bending angle", "bending angle"),
        ((0.0, 0.0, -0.20), "elongation range", "too close"),
        ((0.0, 0.0, -0.50), "elongation range", "too far below"),
    ],
)
def test_unreachable_names_limit_and_nearest(geometry, point, limit, word):
    with pytest.raises(UnreachableError) as info:
        inverse(point, geometry)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.limit == limit and limit in str(err) and word in str(err)
    assert "nearest reachable point" in str(err)
    assert err.index is None
    assert reachable(err.nearest, geometry)
    assert err.distance_m == pytest.approx(np.linalg.norm(np.array(point) - err.nearest))
    np.testing.assert_allclose(nearest_reachable(point, geometry), err.nearest)


def test_chamber_strain_limit(geometry):
    phi = math.radians(120)  # 30 deg off chamber 1: the strain limit binds before 135 deg
    assert float(geometry.bend_limit_rad(phi)) < geometry.max_bending_rad
    p = forward(arm_lengths(2.2, phi, 0.1, geometry), geometry)
    with pytest.raises(UnreachableError, match="chamber strain") as info:
        inverse(p, geometry)
    assert info.value.limits == ("chamber strain",)
    assert reachable(info.value.nearest, geometry)


def test_nearest_is_nearest(geometry):
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 6:
        p = np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.45, -0.1)])
        if reachable(p, geometry):
            continue
        near = nearest_reachable(p, geometry)
        # brute force over a dense grid of the target's vertical half-plane
        phi = math.atan2(p[1], p[0])
        theta = np.linspace(0, float(geometry.bend_limit_rad(phi)), 600)
        le = np.linspace(geometry.elongation_min_m, geometry.elongation_max_m, 300)
        grid = forward(arm_lengths(theta[:, None], phi, le[None, :], geometry), geometry).reshape(
            -1, 3
        )
        brute = np.min(np.linalg.norm(grid - p, axis=1))
        ours = np.linalg.norm(near - p)
        assert ours <= brute + 1e-9
        assert ours >= brute - 1e-3  # the grid is ~0.5 mm fine
        checked += 1


def test_batch_errors_and_mask(geometry):
    pts, _l = reachable_points(geometry, 10, seed=9)
    bad = pts.copy()
    bad[[3, 7]] = [[0.0, 0.0, -0.1], [0.5, 0.0, -0.3]]
    with pytest.raises(UnreachableError) as info:
        inverse(bad, geometry)
    assert info.value.index == 3 and "point 3" in str(info.value)
    lengths, ok = inverse(bad, geometry, return_mask=True)
    assert ok.tolist() == [True] * 3 + [False] + [True] * 3 + [False] + [True] * 2
    assert np.all(np.isnan(lengths[~ok])) and np.all(np.isfinite(lengths[ok]))
    lengths, ok = inverse(bad.reshape(2, 5, 3), geometry, return_mask=True)
    assert lengths.shape == (2, 5, 4) and ok.shape == (2, 5)
    single, ok1 = inverse((0.0, 0.0, -0.1), geometry, return_mask=True)
    assert not ok1 and np.all(np.isnan(single))


def test_bad_input(geometry):
    with pytest.raises(ValueError, match="finite"):
        inverse((math.nan, 0.0, -0.3))
    with pytest.raises(ValueError, match="finite"):
        inverse(np.array([[0.0, math.inf, -0.3]]))
    with pytest.raises(ValueError, match="shape"):
        inverse(np.zeros((4, 2)))
    with pytest.raises(TypeError):
        inverse((0, 0, -0.3), geometry="default")


def test_solve_reports_arc_parameters(geometry):
    s = solve((-0.110, -0.064, -0.270), geometry)
    assert math.degrees(s.phi_rad) == pytest.approx(math.degrees(math.atan2(-0.064, -0.110)) + 360)
    assert s.initial_chamber == 2  # phi = 210.2 deg lies in chamber 2's sector (Eq. 12)
    assert s.radius_m * s.theta_rad == pytest.approx(s.centre_length_m)
    assert np.linalg.norm(forward(s.lengths_m, geometry) - s.point_m) < 1e-12
