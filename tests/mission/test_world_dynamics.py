"""sim.world's dynamics: grasps by the contact model at closing, carried animals, the basket."""

import math

import numpy as np
import pytest

from shared.frames import DEFAULT_MOUNTS, body_to_arm
from shared.messages import ArmTruth, SimVehicleTruth
from sim.arm.contact import burial_reach_m
from sim.world import generate
from sim.world.dynamics import PALM_ABOVE_M, WorldDynamics, stiffness_fraction

WORLD = dict(
    world_seed=5, patch_size_m=10.0, sea_cucumbers=3, urchins=2, scallops=2, current_mps=0.2
)


def vehicle_over(n, e, depth, t_s=0.0, yaw=0.0):
    return SimVehicleTruth(
        stamp_ns=int(t_s * 1e9),
        position_ned_m=(n, e, depth),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
        yaw_rad=yaw,
    )


def arm(tip, closure, t_s=0.0):
    return ArmTruth(
        stamp_ns=int(t_s * 1e9),
        tip_m=list(tip),
        gripper_closure=closure,
        gripper_closed=closure > 0.9,
    )


def grasp_once(dyn, animal, offset_m=0.0, palm_above_m=0.005, t_s=1.0):
    """Put the vehicle so the tip is over the animal (plus an offset north), then close."""
    world = dyn.world
    top = world.depth_m - animal.height_m * (1 - animal.burial)
    tip_arm = np.array([0.0, 0.0, -0.29])
    mount = np.asarray(DEFAULT_MOUNTS.arm_mount_m)
    # base_link origin so that the tip (body = mount + (0, 0, 0.29)) is at (n + off, e, top - palm)
    depth = top - palm_above_m - mount[2] - 0.29
    dyn.on_vehicle(vehicle_over(animal.north_m + offset_m - mount[0], animal.east_m, depth, t_s))
    assert dyn.on_arm(arm(tip_arm, 0.0, t_s)) == []
    return dyn.on_arm(arm(tip_arm, 1.0, t_s + 0.1))


def test_a_good_grasp_uses_the_contact_model_and_carries_the_animal():
    for k in range(40):
        dyn = WorldDynamics(generate({**WORLD, "world_seed": 500 + k}))
        animal = dyn.world.animals[0]
        (event,) = grasp_once(dyn, animal)
        assert event.kind == "grasp" and event.animal_id == animal.id
        assert event.horizontal_error_m < 1e-6 and event.vertical_error_m == 0.0
        assert 0.5 < event.probability <= 0.9  # the model's base success 0.9 times the factors
        assert 0.0 < event.current_m_s < 0.2  # near the seabed the current is slower than 1 m up
        if event.success:
            break
    else:
        pytest.fail("no successful grasp in 40 seeded tries")
    assert dyn.state.held() == animal.id
    # the held animal follows the gripper
    dyn.on_vehicle(vehicle_over(animal.north_m + 1.0, animal.east_m, 9.0, 2.0))
    dyn.on_arm(arm((0.0, 0.0, -0.26), 1.0, 2.0))
    held = dyn.state.animal(animal.id)
    mount_x = DEFAULT_MOUNTS.arm_mount_m[0]
    assert held.place == "gripper"
    assert (held.north_m, held.east_m) == pytest.approx(
        (animal.north_m + 1.0 + mount_x, animal.east_m)
    )


def test_success_rate_follows_the_position_error():
    rates = []
    for offset in (0.0, 0.012, 0.03):
        ok = 0
        for k in range(60):
            dyn = WorldDynamics(generate({**WORLD, "world_seed": 100 + k}))
            a = dyn.world.animals[0]
            (event,) = grasp_once(dyn, a, offset_m=offset)
            assert event.horizontal_error_m == pytest.approx(offset, abs=1e-6)
            ok += event.success
        rates.append(ok / 60)
    assert rates[0] > 0.5 and rates[0] > rates[1] > rates[2] and rates[2] < 0.1, rates


def test_vertical_band_and_nothing_under_the_gripper():
    world = generate(WORLD)
    dyn = WorldDynamics(world)
    a = world.animals[1]
    (high,) = grasp_once(dyn, a, palm_above_m=PALM_ABOVE_M + 0.04)
    # a buried animal needs the palm deeper still (the fingers dig under it)
    deeper = burial_reach_m(a.burial, a.height_m)
    assert high.vertical_error_m == pytest.approx(0.04 + deeper, abs=1e-5) and not high.success
    dyn.on_vehicle(vehicle_over(100.0, 100.0, 9.0, 5.0))
    dyn.on_arm(arm((0.0, 0.0, -0.29), 0.0, 5.0))
    (none,) = dyn.on_arm(arm((0.0, 0.0, -0.29), 1.0, 5.1))
    assert none.animal_id == -1 and "nothing" in none.reason


def test_release_into_the_basket_or_onto_the_seabed():
    world = generate(WORLD)
    basket_arm = body_to_arm(np.asarray(world.basket.drop_m))
    for seed_offset in range(40):  # find a successful grasp, then drop it
        dyn = WorldDynamics(generate({**WORLD, "world_seed": 300 + seed_offset}))
        a = dyn.world.animals[0]
        (event,) = grasp_once(dyn, a)
        if event.success:
            break
    else:
        pytest.fail("no successful grasp in 40 seeded tries")
    assert dyn.over_basket(basket_arm) and not dyn.over_basket(np.array([0.0, 0.0, -0.3]))
    dyn.on_arm(arm(basket_arm, 1.0, 3.0))
    (drop,) = dyn.on_arm(arm(basket_arm, 0.2, 3.1))
    assert drop.kind == "basket" and dyn.state.in_basket() == [a.id]
    # another one let go away from the basket falls on the seabed under the gripper
    b = dyn.world.animals[1]
    for _ in range(20):
        (event,) = grasp_once(dyn, b, t_s=10.0 + _)
        if event.success:
            break
        dyn.on_arm(arm((0.0, 0.0, -0.29), 0.0, 10.5 + _))
        b = dyn.world.animals[1]
    if event.success:
        (fall,) = dyn.on_arm(arm((0.0, 0.0, -0.29), 0.0, 40.0))
        assert fall.kind == "release" and dyn.state.animal(b.id).place == "seabed"


def test_same_seed_same_outcomes_and_a_failed_grasp_nudges():
    def run(seed):
        dyn = WorldDynamics(generate({**WORLD, "world_seed": seed}))
        out = []
        for k, a in enumerate(dyn.world.animals):
            (e,) = grasp_once(dyn, a, offset_m=0.012, t_s=10.0 * k)
            out.append((e.animal_id, e.success, round(e.probability, 6)))
            if e.success:
                dyn.on_arm(arm((0.0, 0.0, -0.29), 0.0, 10.0 * k + 5))
            else:
                moved = dyn.state.animal(a.id)
                assert (
                    0
                    < math.hypot(moved.north_m - a.north_m, moved.east_m - a.east_m)
                    <= 0.03 + 1e-9
                )
        return out

    assert run(11) == run(11)
    assert run(11) != run(12)


def test_stiffness_scale():
    assert stiffness_fraction(1e6) == 0.0 and stiffness_fraction(1e9) == 1.0
    assert 0.4 < stiffness_fraction(3e7) < 0.6
    assert stiffness_fraction(1e3) == 0.0 and stiffness_fraction(1e12) == 1.0


def test_move_refuses_what_is_not_on_the_seabed():
    dyn = WorldDynamics(generate(WORLD))
    dyn.move(2, 1.0, 1.0)
    assert (dyn.state.animal(2).north_m, dyn.state.animal(2).east_m) == (1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        dyn.move(2, float("nan"), 0.0)
    with pytest.raises(KeyError):
        dyn.move(99, 0.0, 0.0)
