import math

import numpy as np
import pytest

from shared.kinematics import (
    PressureLimitError,
    UnreachableError,
    forward,
    line,
    paper_arc,
    paper_line,
)
from shared.kinematics import trajectory as tr
from shared.kinematics.depth import DepthCompensation


def _check_timing(traj, speed):
    steps = np.linalg.norm(np.diff(traj.points_m, axis=0), axis=1)
    assert steps.max() <= 0.5e-3 + 1e-12
    assert steps.min() > 0.49e-3
    np.testing.assert_allclose(np.diff(traj.t_s), steps / speed, rtol=1e-12)
    assert traj.t_s[0] == 0.0


def test_paper_line(geometry):
    traj = paper_line()
    t, pts, lengths, pressures = traj  # unpacks as (t_s, points, lengths, pressures)
    np.testing.assert_allclose(pts[0], tr.PAPER_LINE_START_M)
    np.testing.assert_allclose(pts[-1], tr.PAPER_LINE_END_M)
    length = math.dist(tr.PAPER_LINE_START_M, tr.PAPER_LINE_END_M)
    assert traj.path_length_m == pytest.approx(length)
    assert traj.duration_s == pytest.approx(length / 0.032)  # 32 mm/s: ~8 s
    assert len(t) == math.ceil(length / 0.5e-3) + 1
    _check_timing(traj, 0.032)
    assert lengths.shape == (len(t), 4) and pressures.shape == (len(t), 4)
    assert np.max(np.linalg.norm(forward(lengths, geometry) - pts, axis=1)) < 1e-9
    assert np.all(pressures >= 0) and np.all(pressures < 150e3)


def test_paper_arc_reading():
    traj = paper_arc()
    pts = traj.points_m
    np.testing.assert_allclose(pts[0], tr.PAPER_ARC_START_M, atol=1e-15)
    np.testing.assert_allclose(pts[-1], tr.PAPER_ARC_END_M, atol=1e-15)
    rho = np.hypot(pts[:, 0], pts[:, 1])
    # centred on the arm's axis, radius 65 mm (65.19 mm: A and B both lie there)
    np.testing.assert_allclose(rho, math.hypot(0.055, 0.035), rtol=1e-12)
    assert rho[0] == pytest.approx(0.065, abs=0.25e-3)
    # a 180 deg sweep, counter-clockwise seen from above (through the -y side)
    azim = np.unwrap(np.arctan2(pts[:, 1], pts[:, 0]))
    assert azim[-1] - azim[0] == pytest.approx(math.pi)
    assert np.all(np.diff(azim) > 0)
    assert pts[np.argmin(pts[:, 1]), 1] == pytest.approx(-rho[0], abs=1e-6)
    # z linear in the azimuth, from -285 to -320 mm
    np.testing.assert_allclose(
        pts[:, 2], -0.285 + (azim - azim[0]) / math.pi * (-0.035), atol=1e-12
    )
    helix = math.hypot(math.pi * rho[0], 0.035)
    assert traj.path_length_m == pytest.approx(helix, rel=1e-5)  # sum of 0.5 mm chords
    assert traj.duration_s == pytest.approx(helix / 0.045, rel=1e-5)  # 45 mm/s: ~4.6 s
    _check_timing(traj, 0.045)


def test_arc_clockwise_and_centre():
    pts = tr.arc_points(
        (0.05, 0.0, -0.3), (0.0, 0.05, -0.3), center_xy_m=(0.0, 0.0), clockwise=True
    )
    azim = np.unwrap(np.arctan2(pts[:, 1], pts[:, 0]))
    assert azim[-1] - azim[0] == pytest.approx(-1.5 * math.pi)
    off = tr.arc_points((0.06, 0.01, -0.3), (0.04, 0.01, -0.3), center_xy_m=(0.05, 0.01))
    np.testing.assert_allclose(np.hypot(off[:, 0] - 0.05, off[:, 1] - 0.01), 0.01)
    with pytest.raises(ValueError, match="axis"):
        tr.arc_points((0.0, 0.0, -0.3), (0.01, 0.0, -0.3))


def test_refused_before_motion_naming_first_bad_point():
    start, end = (-0.05, 0.0, -0.28), (0.25, 0.0, -0.28)  # runs out of reach on the +x side
    with pytest.raises(UnreachableError) as info:
        line(start, end, 0.03)
    err = info.value
    pts = tr.line_points(start, end)
    from shared.kinematics import reachable

    first_bad = int(np.argmin(reachable(pts)))
    assert err.index == first_bad > 0
    assert f"point {first_bad} of {len(pts)}" in str(err) and "trajectory refused" in str(err)
    np.testing.assert_allclose(err.point, pts[first_bad])
    assert err.limit in ("bending angle", "chamber strain", "elongation range")


def test_depth_compensated_pressures_and_refusal():
    shallow = paper_line()
    deep = paper_line(depth_m=10.0)
    head = 1025 * 9.80665 * 10.0
    np.testing.assert_allclose(deep.pressures_pa, shallow.pressures_pa + head)
    fresh = paper_line(depth_m=10.0, compensation=DepthCompensation(density_kg_m3=1000.0))
    np.testing.assert_allclose(fresh.pressures_pa, shallow.pressures_pa + 1000 * 9.80665 * 10.0)
    with pytest.raises(PressureLimitError) as info:
        paper_line(depth_m=45.0)  # the far end needs ~107 kPa on the elongation channel
    err = info.value
    assert err.limit == "channel maximum" and "trajectory refused: point" in str(err)
    assert "500 kPa" in str(err) and err.max_depth_m is not None and err.max_depth_m < 45.0
    i = err.index[0]
    assert shallow.pressures_pa[i].max() + 1025 * 9.80665 * 45.0 > 500e3
    assert np.all(shallow.pressures_pa[:i].max(axis=1) + 1025 * 9.80665 * 45.0 <= 500e3)


def test_bad_arguments():
    with pytest.raises(ValueError, match="speed"):
        line((0, 0, -0.28), (0.01, 0, -0.28), 0.0)
    with pytest.raises(ValueError, match="finite point"):
        tr.line_points((0, 0), (0, 0, -0.3))
    single = line((0.0, 0.0, -0.28), (0.0, 0.0, -0.28), 0.01)
    assert len(single.t_s) == 1 and single.duration_s == 0.0
