"""How a grasp is judged after closing (pure): the spot on the seabed, then the view between the
fingers."""

import pytest

from services.sequencer.picker import (
    EMPTY_DIFFERENCE,
    FULL_DIFFERENCE,
    HELD_DIFFERENCE,
    SEEN_AGAIN,
    grasp_taken,
    spot_verdict,
)


def test_the_spot_is_there_gone_or_unclear():
    assert spot_verdict(SEEN_AGAIN, 0) == "there"
    assert spot_verdict(SEEN_AGAIN - 1, 7) == "gone"  # one stray detection on the sand
    assert spot_verdict(0, 1) == "unclear" and spot_verdict(0, 0) == "unclear"


def test_an_animal_still_at_the_spot_outweighs_a_changed_view_unless_the_gripper_is_full():
    # an empty gripper once changed the view by 19 in a sim dive
    assert not grasp_taken(19.0, "there")
    assert not grasp_taken(None, "there")
    assert grasp_taken(FULL_DIFFERENCE + 10, "there")  # a neighbour lies there


def test_gone_from_the_seabed_is_held_unless_the_gripper_looks_empty():
    assert grasp_taken((HELD_DIFFERENCE + EMPTY_DIFFERENCE) / 2, "gone")
    assert grasp_taken(None, "gone")
    assert not grasp_taken(EMPTY_DIFFERENCE - 2, "gone")  # nudged away, not held


@pytest.mark.parametrize("diff, taken", [(None, False), (EMPTY_DIFFERENCE, False),
                                         (HELD_DIFFERENCE, True)])  # fmt: skip
def test_an_unclear_spot_leaves_it_to_the_view(diff, taken):
    assert grasp_taken(diff, "unclear") is taken
