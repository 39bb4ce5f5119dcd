"""Perception's identity across frames (pure): an animal keeps its track id while in view."""

from services.perception.tracks import FrameTracker


def test_an_animal_keeps_its_id_while_seen_and_a_neighbour_gets_its_own():
    tr = FrameTracker(radius_m=0.15, timeout_s=3.0)
    a, b = tr.assign(0.0, [("urchin", (1.0, 1.0), None), ("urchin", (1.0, 1.3), None)])
    assert a != b
    # the vehicle drifted: both moved 5 cm in the frame, listed the other way round
    b2, a2 = tr.assign(0.2, [("urchin", (1.05, 1.3), None), ("urchin", (1.05, 1.0), None)])
    assert (a2, b2) == (a, b)
    # seen from higher up as another species, close by: the same animal
    (a3,) = tr.assign(0.4, [("scallop", (1.06, 1.02), None)])
    assert a3 == a


def test_a_track_ends_when_not_seen_and_unplaced_detections_get_none():
    tr = FrameTracker(radius_m=0.15, timeout_s=3.0)
    (a,) = tr.assign(0.0, [("sea_cucumber", None, (0.3, 0.1))])  # no DVL: base_link
    (same,) = tr.assign(1.0, [("sea_cucumber", None, (0.32, 0.1))])
    (later,) = tr.assign(5.0, [("sea_cucumber", None, (0.32, 0.1))])
    assert same == a and later != a
    assert tr.assign(5.1, [("urchin", None, None)]) == [None]
