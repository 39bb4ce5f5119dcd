import numpy as np
import pytest

from shared.kinematics import DepthCompensation, PressureLimitError, compensate, default_calibration
from shared.kinematics.depth import G0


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
