"""The paper's field seabed (pure): look-alikes, suspended sand, burial, the current at 2 m/s."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.frames import DEFAULT_MOUNTS
from shared.messages import ArmTruth, SimVehicleTruth
from sim.arm.contact import (
    arm_drag_deflection_m,
    closure_needed,
    drag_offset_arm_m,
    grasp_factors,
    grasp_probability,
)
from sim.world import DynamicState, WorldStateError, generate
from sim.world.current import CurrentField
from sim.world.dynamics import WorldDynamics

FIELD = dict(world_seed=3, patch_size_m=10.0, sea_cucumbers=2, urchins=2, scallops=2)


def test_lookalikes_are_seeded_declared_and_clear_of_the_animals():
    w = generate({**FIELD, "lookalikes_per_m2": 0.1, "empty_shells_per_m2": 0.05})
    assert len(w.lookalikes) == 10 + 5
    assert sum(k.kind == "empty_shell" for k in w.lookalikes) == 5
    assert {k.kind for k in w.lookalikes} == {"urchin_stone", "cucumber_stone", "empty_shell"}
    again = generate({**FIELD, "lookalikes_per_m2": 0.1, "empty_shells_per_m2": 0.05})
    assert again.lookalikes == w.lookalikes
    # adding look-alikes moves no animal and no stone (their own random stream)
    none = generate({**FIELD, "lookalikes_per_m2": 0.0, "empty_shells_per_m2": 0.0})
    assert none.lookalikes == () and none.animals == w.animals and none.stones == w.stones
    for k in w.lookalikes:
        assert k.event == ("shell" if k.kind == "empty_shell" else "stone")
        for a in w.animals:
            assert math.hypot(a.north_m - k.north_m, a.east_m - k.east_m) > 0.5 * (
                a.length_m + k.length_m
            )


def test_turbidity_grows_with_the_current_above_the_onset():
    calm, slow, strong = (generate({**FIELD, "current_mps": v}) for v in (0.2, 0.5, 2.0))
    assert calm.water == slow.water  # no sand in suspension at or below 0.5 m/s
    assert strong.water.turbidity == pytest.approx(1.0 + 1.2 * 1.5)
    assert all(s > c for s, c in zip(strong.water.attenuation_rgb_per_m,
                                      calm.water.attenuation_rgb_per_m, strict=True))  # fmt: skip
    assert strong.water.snow_per_frame > 5 * calm.water.snow_per_frame
    clear = generate({**FIELD, "current_mps": 2.0, "suspension_per_mps": 0.0})
    assert clear.water == calm.water


def test_the_current_at_2_mps_boundary_layer_and_gusts():
    w = generate({**FIELD, "current_mps": 2.0, "gust_fraction": 0.2})
    c: CurrentField = w.current
    assert c.gust_fraction == 0.2
    heights = np.array([0.02, 0.15, 0.4, 1.0, 3.0])
    ts = np.linspace(0.0, 120.0, 241)
    speeds = np.array(
        [[np.hypot(*c.velocity_ned_mps(0.0, 0.0, 10.0 - h, t, 10.0)[:2]) for t in ts]
         for h in heights]
    )  # fmt: skip
    means = speeds.mean(axis=1)
    assert means[3] == pytest.approx(2.0, rel=0.03)  # the mean is given 1 m up
    assert np.all(np.diff(means) > 0)  # slower towards the seabed (1/7 power law)
    assert means[1] == pytest.approx(2.0 * 0.15 ** (1 / 7), rel=0.03)
    assert speeds[3].max() == pytest.approx(2.4, rel=0.02)  # gusts: +- 20 %
    assert speeds[3].min() == pytest.approx(1.6, rel=0.02)
    assert np.hypot(*c.velocity_ned_mps(0.0, 0.0, 10.01, 0.0, 10.0)[:2]) == 0.0  # in the sand


def test_burial_needs_a_deeper_reach_and_more_closure():
    assert closure_needed(0.0) == pytest.approx(0.9)
    assert closure_needed(0.25) == pytest.approx(0.95) and closure_needed(0.5) == 1.0
    open_ = grasp_factors(0.0, 0.08, 0.3, closure=0.93, burial=0.0)
    buried = grasp_factors(0.0, 0.08, 0.3, closure=0.93, burial=0.4)
    assert open_["closure"] == 1.0 and buried["closure"] == 0.0
    assert grasp_probability(0.0, 0.08, 0.3, closure=1.0, burial=0.5) > 0.7


def test_the_current_bends_the_arm_along_the_flow():
    assert arm_drag_deflection_m(0.2) < 0.001 and 0.03 < arm_drag_deflection_m(2.0) < 0.06
    assert arm_drag_deflection_m(2.0) == pytest.approx(4 * arm_drag_deflection_m(1.0))
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -0.15], [0.0, 0.0, -0.30]])
    bent = drag_offset_arm_m(pts, (0.0, 2.0))
    assert bent[0] == pytest.approx(pts[0])  # the mount does not move
    assert bent[2, 1] == pytest.approx(arm_drag_deflection_m(2.0))
    assert 0 < bent[1, 1] < bent[2, 1] and bent[:, 0] == pytest.approx(0.0)


def _truths(lookalike, depth_above_top_m=0.005, t_s=1.0):
    mount = np.asarray(DEFAULT_MOUNTS.arm_mount_m)
    top = 10.0 - lookalike.height_m * (1 - lookalike.burial)
    depth = top - depth_above_top_m - mount[2] - 0.29
    vehicle = SimVehicleTruth(
        stamp_ns=int(t_s * 1e9),
        position_ned_m=(lookalike.north_m - mount[0], lookalike.east_m, depth),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
    )

    def arm(closure, t):
        return ArmTruth(stamp_ns=int(t * 1e9), tip_m=[0.0, 0.0, -0.29], gripper_closure=closure)

    return vehicle, arm(0.0, t_s), arm(1.0, t_s + 0.1)


def test_grasping_a_lookalike_reports_stone_or_shell_and_the_basket_counts_it():
    counts = {"stone": 0, "shell": 0}
    placed = None
    for k in range(30):
        w = generate({**FIELD, "world_seed": 40 + k, "lookalikes_per_m2": 0.05,
                      "empty_shells_per_m2": 0.05, "current_mps": 0.2})  # fmt: skip
        dyn = WorldDynamics(w)
        target = w.lookalikes[k % len(w.lookalikes)]
        vehicle, opened, closed = _truths(target)
        dyn.on_vehicle(vehicle)
        dyn.on_arm(opened)
        (event,) = dyn.on_arm(closed)
        assert event.kind == target.event and event.lookalike_id == target.id
        assert event.animal_id == -1 and event.species == target.mimics
        counts[event.kind] += 1
        if event.success and placed is None:
            assert dyn.state.held_lookalike() == target.id and dyn.state.held() is None
            basket = np.asarray(w.basket.drop_m)
            from shared.frames import body_to_arm

            drop = body_to_arm(basket)
            dyn.on_arm(ArmTruth(stamp_ns=2_000_000_000, tip_m=list(drop), gripper_closure=1.0))
            (dropped,) = dyn.on_arm(
                ArmTruth(stamp_ns=2_100_000_000, tip_m=list(drop), gripper_closure=0.0)
            )
            assert dropped.kind == "basket" and dropped.lookalike_id == target.id
            assert dyn.state.lookalikes_in_basket() == [target.id]
            assert dyn.state.in_basket() == []  # no animal placed
            msg = dyn.state.to_message()
            back = DynamicState.from_message(w, msg)
            assert back.lookalikes_in_basket() == [target.id]
            placed = target.id
    assert counts["stone"] > 0 and counts["shell"] > 0 and placed is not None


def test_a_state_with_two_things_in_the_gripper_is_refused():
    w = generate({**FIELD, "lookalikes_per_m2": 0.05})
    s = DynamicState(w)
    s.grasp(0)
    with pytest.raises(WorldStateError, match="holds animal 0"):
        s.grasp_lookalike(0)
    msg = s.to_message()
    msg.lookalikes[0].place = "gripper"
    with pytest.raises(WorldStateError, match="2 things in the gripper"):
        DynamicState.from_message(w, msg)


def test_the_arm_feels_the_current_less_the_vehicles_own_drift():
    from sim.arm.service import ArmDepth, flow_arm_m_s

    east = SimVehicleTruth(
        position_ned_m=(0.0, 0.0, 9.0),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
        current_ned_m_s=(0.0, 1.0, 0.0),
        yaw_rad=0.0,
    )
    assert flow_arm_m_s(east) == pytest.approx((0.0, -1.0))  # to starboard: arm y is port
    east.yaw_rad = math.pi / 2  # facing east: the flow comes from behind
    assert flow_arm_m_s(east) == pytest.approx((1.0, 0.0), abs=1e-9)
    east.velocity_ned_m_s = (0.0, 1.0, 0.0)  # drifting with the water: no flow past the arm
    assert flow_arm_m_s(east) == pytest.approx((0.0, 0.0), abs=1e-9)
    depth = ArmDepth("auto", DEFAULT_MOUNTS.arm_mount_m)
    east.velocity_ned_m_s = (0.0, 0.0, 0.0)
    depth.on_truth(east, now_s=10.0)
    assert depth.flow_m_s(10.5) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert depth.flow_m_s(20.0) == (0.0, 0.0)  # stale truth: no simulated current
