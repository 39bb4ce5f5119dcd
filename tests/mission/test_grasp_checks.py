"""How a grasp is judged after closing (pure): the view between the fingers, then the spot."""

from services.sequencer.picker import EMPTY_DIFFERENCE, HELD_DIFFERENCE, grasp_taken


def test_a_clear_view_between_the_fingers_decides_whatever_lies_at_the_spot():
    assert grasp_taken(HELD_DIFFERENCE + 30, gone_from_seabed=False)  # a neighbour stays there
    assert not grasp_taken(EMPTY_DIFFERENCE - 5, gone_from_seabed=True)  # nudged away, not held


def test_an_unclear_view_or_none_leaves_it_to_the_spot():
    middle = (HELD_DIFFERENCE + EMPTY_DIFFERENCE) / 2
    assert grasp_taken(middle, gone_from_seabed=True)
    assert not grasp_taken(middle, gone_from_seabed=False)
    assert grasp_taken(None, gone_from_seabed=True) and not grasp_taken(None, False)
