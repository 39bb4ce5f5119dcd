"""The world's dynamic state: moves, their refusals, and the WorldState message both ways."""

from __future__ import annotations

import pytest

from shared.messages import AnimalState, WorldState, decode, encode
from sim.world import DynamicState, WorldStateError, generate


@pytest.fixture(scope="module")
def world():
    return generate({"world_seed": 21, "sea_cucumbers": 3, "urchins": 2, "scallops": 2})


def test_a_new_state_has_every_animal_where_it_was_generated(world):
    s = DynamicState(world)
    assert s.on_seabed() == list(range(7)) and s.held() is None and s.in_basket() == []
    assert not any(s.moved(i) for i in range(7))


def test_grasp_carry_and_drop_into_the_basket(world):
    s = DynamicState(world)
    s.grasp(2)
    assert s.held() == 2 and s.place(2) == "gripper" and s.moved(2)
    assert s.drop_in_basket() == 2
    assert s.in_basket() == [2] and s.held() is None


def test_release_puts_the_animal_on_the_sand_where_it_fell(world):
    s = DynamicState(world)
    s.grasp(1)
    s.release(world.animals[1].north_m + 0.2, world.animals[1].east_m, yaw_rad=0.5)
    a = s.animal(1)
    assert a.place == "seabed" and a.yaw_rad == 0.5 and s.moved(1)


@pytest.mark.parametrize(
    "moves, words",
    [
        (lambda s: (s.grasp(0), s.grasp(1)), "holds animal 0"),
        (lambda s: (s.grasp(0), s.drop_in_basket(), s.grasp(0)), "it is in the basket"),
        (lambda s: s.drop_in_basket(), "holds nothing"),
        (lambda s: s.release(0.0, 0.0), "holds nothing"),
        (lambda s: (s.grasp(0), s.release(float("nan"), 0.0)), "finite"),
    ],
)
def test_moves_that_make_no_sense_are_refused_with_the_reason(world, moves, words):
    with pytest.raises(WorldStateError, match=words):
        moves(DynamicState(world))


def test_an_unknown_animal_is_refused_naming_the_world(world):
    with pytest.raises(KeyError, match="world 21 has no animal 99"):
        DynamicState(world).grasp(99)


def test_nearest_on_seabed_counts_the_body_not_just_the_centre(world):
    s = DynamicState(world)
    a = world.animals[3]
    assert s.nearest_on_seabed(a.north_m + a.length_m / 2, a.east_m, 0.01) == 3
    assert s.nearest_on_seabed(a.north_m + a.length_m / 2 + 0.3, a.east_m + 5.0, 0.01) is None
    s.grasp(3)
    assert s.nearest_on_seabed(a.north_m, a.east_m, 0.01) != 3


def test_the_message_survives_the_wire(world):
    s = DynamicState(world)
    s.grasp(4)
    wire = encode(s.to_message(123))
    back = DynamicState.from_message(world, decode(wire, WorldState))
    assert back.held() == 4 and back.to_message(123) == s.to_message(123)


def test_a_partial_message_leaves_the_others_as_generated(world):
    msg = WorldState(seed=21, animals=[AnimalState(id=5, place="basket")])
    s = DynamicState.from_message(world, msg)
    assert s.in_basket() == [5] and s.on_seabed() == [0, 1, 2, 3, 4, 6]


@pytest.mark.parametrize(
    "msg, words",
    [
        (WorldState(seed=22), "seed 22, this world is seed 21"),
        (WorldState(seed=21, animals=[AnimalState(id=9)]), "names animal 9"),
        (WorldState(seed=21, animals=[AnimalState(id=1), AnimalState(id=1)]), "twice"),
        (
            WorldState(
                seed=21,
                animals=[AnimalState(id=1, place="gripper"), AnimalState(id=2, place="gripper")],
            ),
            "2 animals in the gripper",
        ),
    ],
)
def test_a_message_that_does_not_fit_the_world_is_refused(world, msg, words):
    with pytest.raises(WorldStateError, match=words):
        DynamicState.from_message(world, msg)
