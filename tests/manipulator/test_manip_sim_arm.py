"""The simulated soft arm's true physics and the gripper's contact model (pure)."""

import numpy as np
import pytest

from shared.kinematics import default_calibration, forward, inverse
from shared.kinematics.depth import G0
from sim.arm.contact import BASE_SUCCESS, TOLERANCE_M, grasp, grasp_factors, grasp_probability
from sim.arm.model import TrueArm, gripper_closure

CAL = default_calibration()
TARGET = np.array([0.12, 0.0, -0.30])


def settle(arm: TrueArm, p0: np.ndarray, start: np.ndarray | None = None, steps: int = 30):
    start = np.zeros(4) if start is None else start
    for k in np.linspace(0.0, 1.0, steps):
        lengths = arm.lengths(start + k * (p0 - start))
    return lengths


def test_without_errors_the_true_arm_is_the_model():
    arm = TrueArm(gain_error=(0.0, 0.0, 0.0, 0.0), hysteresis_pa=0.0, hysteresis_fraction=0.0)
    p0 = CAL.lengths_to_pressures(inverse(TARGET))
    assert np.allclose(arm.tip(settle(arm, p0)), TARGET, atol=1e-6)


def test_the_default_true_arm_has_a_few_mm_of_model_error():
    arm = TrueArm()
    p0 = CAL.lengths_to_pressures(inverse(TARGET))
    err = np.linalg.norm(arm.tip(settle(arm, p0)) - TARGET)
    assert 1e-3 < err < 10e-3


def test_hysteresis_depends_on_the_way_there():
    arm = TrueArm(gain_error=(0.0, 0.0, 0.0, 0.0), hysteresis_pa=1000.0, hysteresis_fraction=0.0)
    p = np.array([40e3, 0.0, 0.0, 40e3])
    up = settle(arm, p)
    down = settle(arm, p, start=np.array([80e3, 0.0, 0.0, 80e3]))
    lo, hi = (
        CAL.pressures_to_lengths(p - [1e3, 0, 0, 1e3]),
        CAL.pressures_to_lengths(p + [1e3, 0, 0, 1e3]),
    )
    assert np.allclose(up[[0, 3]], lo[[0, 3]]) and np.allclose(down[[0, 3]], hi[[0, 3]])


def test_depth_head_is_removed_and_a_crushed_chamber_stays_at_rest():
    arm = TrueArm()
    head = 1025.0 * G0 * 20.0
    assert np.allclose(arm.differential_pa([head + 5e3, head], 20.0), [5e3, 0.0])
    lengths = arm.lengths(arm.differential_pa(np.zeros(4), 20.0))  # vented at 20 m
    rest = np.array([0.1, 0.1, 0.1, 0.06])
    assert np.allclose(lengths, rest) and np.allclose(arm.tip(lengths), forward(rest))


def test_gripper_closure():
    assert gripper_closure(-3e3, 50e3) == 0.0
    assert gripper_closure(25e3, 50e3) == 0.5
    assert gripper_closure(80e3, 50e3) == 1.0


def test_grasp_probability_falls_off_past_the_papers_tolerance():
    p = [grasp_probability(e, 0.08, 0.3) for e in (0.0, 0.005, TOLERANCE_M, 0.02, 0.03)]
    assert p == sorted(p, reverse=True)
    assert p[0] > 0.8 and p[-1] < 0.02
    # "tolerated up to 13.4 mm": still >= 92 % of a perfect grasp there, half at 1.25 x
    assert grasp_probability(TOLERANCE_M, 0.08, 0.0) > 0.92 * BASE_SUCCESS
    assert grasp_probability(1.25 * TOLERANCE_M, 0.08, 0.0) == pytest.approx(BASE_SUCCESS / 2)
    assert grasp_probability(1.5 * TOLERANCE_M, 0.08, 0.0) < 0.1 * BASE_SUCCESS


def test_grasp_factors_size_stiffness_current_closure():
    base = grasp_probability(0.004, 0.08, 0.0)
    assert grasp_probability(0.004, 0.20, 0.0) == 0.0  # does not fit
    assert grasp_probability(0.004, 0.01, 0.0) < 0.5 * base  # too small, slips
    assert grasp_probability(0.004, 0.08, 1.0) < base  # rigid: slips a little more
    # the current swings the soft arm: little at 0.2 m/s, much at the paper's 2 m/s
    assert grasp_probability(0.004, 0.08, 0.0, current_m_s=0.2) > 0.99 * base
    assert grasp_probability(0.004, 0.08, 0.0, current_m_s=2.0) < 0.4 * base
    assert grasp_probability(0.004, 0.08, 0.0, closure=0.5) == 0.0
    # a bigger animal tolerates a bigger offset
    assert grasp_probability(0.016, 0.12, 0.0) > grasp_probability(0.016, 0.05, 0.0)


def test_grasp_draws_are_seeded_and_explain_failures():
    rng = np.random.default_rng(7)
    outcomes = [grasp(0.004, 0.08, 0.2, rng=rng) for _ in range(400)]
    rate = np.mean([o.success for o in outcomes])
    assert abs(rate - outcomes[0].probability) < 0.06
    miss = grasp(0.04, 0.08, 0.2, rng=np.random.default_rng(1))
    assert not miss.success and "off the animal's centre" in miss.reason
    shut = grasp(0.0, 0.08, 0.2, closure=0.2, rng=np.random.default_rng(1))
    assert not shut.success and "not closed" in shut.reason


@pytest.mark.parametrize(
    "args", [(-0.01, 0.08, 0.5), (0.01, 0.0, 0.5), (0.01, 0.08, 1.5), (float("nan"), 0.08, 0.5)]
)
def test_grasp_refuses_bad_inputs(args):
    with pytest.raises(ValueError):
        grasp_factors(*args)


def test_arm_depth_prefers_the_simulated_vehicle_and_falls_back_to_telemetry():
    from shared.messages import SimVehicleTruth, VehicleTelemetry
    from sim.arm.service import ArmDepth

    depth = ArmDepth("auto", (0.2, 0.0, 0.15))
    assert depth.depth_m(0.0) == 0.0
    depth.on_telemetry(VehicleTelemetry(depth_m=10.0))
    assert depth.depth_m(0.0) == pytest.approx(10.15)
    pitch_up = SimVehicleTruth(
        position_ned_m=(0.0, 0.0, 12.0),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
        depth_m=12.0,
        pitch_rad=np.radians(10.0),
    )
    depth.on_truth(pitch_up, 5.0)
    # nose up: the mount, 0.2 m forward, rises by 0.2 sin(10 deg)
    expected = 12.0 - 0.2 * np.sin(np.radians(10)) + 0.15 * np.cos(np.radians(10))
    assert depth.depth_m(5.5) == pytest.approx(expected)
    assert depth.depth_m(7.0) == pytest.approx(10.15)  # truth gone quiet: the telemetry again
    only_sim = ArmDepth("sim", (0.2, 0.0, 0.15))
    only_sim.on_telemetry(VehicleTelemetry(depth_m=10.0))
    assert only_sim.depth_m(0.0) == 0.0
