import numpy as np
import pytest

from shared.kinematics import DepthCompensation, PressureLimitError, compensate, default_calibration
from shared.kinematics.depth import G0, depth_below_m, tip_depth_m


def test_eq15_numbers():
    p0 = np.array([10e3, 20e3, 0.0, 50e3])
    out = compensate(p0, 10.0)
    np.testing.assert_allclose(out, p0 + 1025 * 9.80665 * 10.0)
    assert G0 == 9.80665
    fresh = DepthCompensation(density_kg_m3=1000.0)
    np.testing.assert_allclose(fresh.compensate(p0, 10.0), p0 + 98066.5)
    np.testing.assert_allclose(fresh.differential(fresh.compensate(p0, 10.0), 10.0), p0)
    np.testing.assert_array_equal(compensate(p0, 0.0), p0)


def test_vectorised_with_per_sample_depth():
    p0 = np.zeros((3, 4)) + 20e3
    out = compensate(p0, np.array([0.0, 5.0, 10.0]))
    np.testing.assert_allclose(out[:, 0], 20e3 + 1025 * G0 * np.array([0.0, 5.0, 10.0]))
    assert compensate(np.zeros((2, 3, 4)), 1.0).shape == (2, 3, 4)


def test_deep_water_is_refused_with_the_limit_named():
    p0 = np.array([[0.0, 0.0, 0.0, 45e3], [50e3, 0.0, 10e3, 100e3]])
    with pytest.raises(PressureLimitError) as info:
        compensate(p0, 45.0)
    err = info.value
    assert isinstance(err, ValueError)
    # the first offending channel of the first offending sample (C order)
    assert err.limit == "channel maximum" and err.index == (1,) and err.channel == 0
    assert "500 kPa channel maximum" in str(err) and "sample 1: bending chamber 1" in str(err)
    assert err.max_depth_m == pytest.approx((500e3 - 100e3) / (1025 * G0))
    # at ~50 m even an unpressurised chamber needs more than the driver has
    with pytest.raises(PressureLimitError, match="allowed down to 49.7 m"):
        compensate(np.zeros(4), 50.0)
    assert compensate(np.zeros(4), 49.0).max() < 500e3


def test_chamber_differential_maximum():
    comp = DepthCompensation.from_calibration(default_calibration())
    with pytest.raises(PressureLimitError, match="chamber differential maximum") as info:
        comp.compensate([0.0, 155e3, 0.0, 0.0], 0.0)
    assert info.value.channel == 1 and info.value.max_pa == 150e3
    custom = DepthCompensation(differential_max_pa=(100e3,))
    with pytest.raises(PressureLimitError):
        custom.compensate([0.0, 0.0, 0.0, 0.0, 120e3], 1.0)  # 5 channels: the gripper too
    with pytest.raises(ValueError, match="differential limits"):
        DepthCompensation().compensate(np.zeros(5), 1.0)


def test_bad_values():
    with pytest.raises(ValueError, match="depth"):
        compensate(np.zeros(4), -1.0)
    with pytest.raises(ValueError, match=">= 0"):
        compensate(np.array([-1.0, 0, 0, 0]), 1.0)
    with pytest.raises(ValueError, match="density"):
        DepthCompensation(density_kg_m3=0.0)


def test_tip_depth_follows_the_vehicles_pitch_and_roll():
    """The default mount (0.20, 0, 0.15) in base_link, the tip 0.28 m straight below it
    (arm_mount (0, 0, -0.28)): body offset (0.20, 0, 0.43). Pitched 20 degrees nose down at
    10 m, by hand: 10 + sin(20) 0.20 + cos(20) 0.43 = 10 + 0.068404 + 0.404068 = 10.472472 m;
    nose up: 10 - 0.068404 + 0.404068 = 10.335664 m. Level: 10.43 m (0.43 below the vehicle)."""
    mount, tip = (0.20, 0.0, 0.15), (0.0, 0.0, -0.28)
    down = -np.radians(20.0)  # ArduPilot: positive pitch is nose up
    assert tip_depth_m(10.0, 0.0, down, mount, tip) == pytest.approx(10.472472, abs=1e-6)
    assert tip_depth_m(10.0, 0.0, -down, mount, tip) == pytest.approx(10.335664, abs=1e-6)
    assert tip_depth_m(10.0, 0.0, 0.0, mount, tip) == pytest.approx(10.43)
    assert tip_depth_m(10.0, 0.0, 0.0, mount) == pytest.approx(10.15)  # the mount itself
    # Eq. 15 takes the tip's depth: p_d = p_0 + rho g h_tip = 50 kPa + 1025 * 9.80665 * 10.472472
    p0 = np.array([50e3, 0.0, 0.0, 20e3])
    pd = compensate(p0, tip_depth_m(10.0, 0.0, down, mount, tip))
    np.testing.assert_allclose(pd[0], 50e3 + 105267.36, atol=0.01)
    # roll to starboard 20 degrees moves a port-side (y < 0 in body) point up
    assert depth_below_m((0.0, -0.1, 0.0), np.radians(20.0), 0.0) == pytest.approx(
        -0.1 * np.sin(np.radians(20.0))
    )
    # batches of tip points (a path), with a y to port in arm_mount = -y in base_link
    many = tip_depth_m(5.0, np.radians(20.0), 0.0, mount, [[0, 0.1, -0.28], [0, -0.1, -0.28]])
    assert many.shape == (2,) and many[0] < many[1]
