"""Look-alikes on frames rendered by the simulated camera: stones shaped like urchins and empty
scallop shells are rejected (``detect_all`` marks them, ``detect`` drops them), the animals
around them are still found, and the rule's features on a drawn blob."""

import cv2
import numpy as np
import pytest

from services.perception.detector import ColourDetector
from services.perception.lookalike import BlobShape, LookalikeRules, lookalike
from tests.perception.dataset import frames, score

LOOKALIKES = dict(lookalikes_per_m2=0.6, empty_shells_per_m2=0.3)
# taken for a target at most this often, of the look-alikes fully in view (cucumber stones:
# not told apart yet, see services/perception/lookalike.py)
# measured (48 frames per altitude): urchin stones 0 of 11 / 0 of 22, shells 1 of 9 / 1 of 19
MAX_TAKEN = {"urchin_stone": 0.05, "empty_shell": 0.15}
MIN_RECALL = 0.85  # test_detector's


def _inside(box, point) -> bool:
    x0, y0, x1, y1 = box
    return x0 <= point[0] <= x1 and y0 <= point[1] <= y1


@pytest.fixture(scope="module", params=[0.33, 0.6], ids=lambda a: f"{a}m")
def seen(request):
    """Per look-alike kind: (fully in view, taken as a target, rejected) counts, and the
    frames."""
    data = frames(48, seed=5, altitudes=(request.param,), world=LOOKALIKES, centre_on="lookalikes")
    det, counts = ColourDetector(), {}
    for f in data:
        found = det.detect_all(f.image, f.m_per_px, f.mask)
        for v in f.lookalikes:
            if v.truncated:
                continue
            near = [d for d in found if _inside(v.bbox_px, d.center_px)]
            c = counts.setdefault(v.species, [0, 0, 0])
            c[0] += 1
            c[1] += any(d.rejected is None for d in near)
            c[2] += any(d.rejected is not None for d in near)
    print(f"\nat {request.param} m: " + ", ".join(f"{k} {c[0]} seen, {c[1]} taken, {c[2]} "
          f"rejected" for k, c in sorted(counts.items())))  # fmt: skip
    return counts, data


def test_stones_and_shells_are_not_taken_for_animals(seen):
    counts, _ = seen
    for kind, limit in MAX_TAKEN.items():
        n, taken, rejected = counts[kind]
        assert n >= 8, f"too few {kind} in view: {n}"
        assert taken <= limit * n, f"{kind}: {taken} of {n} taken for animals"
        assert rejected >= 3, f"{kind}: only {rejected} of {n} rejected as look-alikes"


def test_the_animals_among_them_are_still_found():
    data = frames(48, seed=11, world=LOOKALIKES)  # test_detector's frames, look-alikes added
    s = score(ColourDetector(), data)
    print(f"\namong look-alikes: TP {s.true_pos} FP {s.false_pos} FN {s.false_neg}: precision "
          f"{s.precision:.3f} recall {s.recall:.3f}")  # fmt: skip
    # precision is not asserted: stones like sea cucumbers are still taken for them
    assert s.true_pos >= 30 and s.recall >= MIN_RECALL


def test_rejected_blobs_say_what_they_are(seen):
    _, data = seen
    det = ColourDetector()
    kinds = {
        (d.species, d.rejected) for f in data for d in det.detect_all(f.image, f.m_per_px, f.mask)
    }
    assert ("urchin", "stone") in kinds and ("scallop", "shell") in kinds
    assert {r for _, r in kinds} <= {None, "stone", "shell"}


def test_a_smooth_dark_purple_disc_is_a_stone():
    img = np.full((200, 200, 3), (120, 150, 110), np.uint8)
    cv2.circle(img, (100, 100), 24, (40, 15, 45), -1)
    found = ColourDetector().detect_all(img, 0.002)
    assert [(d.species, d.rejected) for d in found] == [("urchin", "stone")]
    assert ColourDetector().detect(img, 0.002) == []


def test_the_rule_and_its_thresholds():
    rules = LookalikeRules()
    smooth = BlobShape(roughness=1.02, halo=0.01, valve=0.0)
    assert lookalike("urchin", smooth, rules) == "stone"
    assert lookalike("urchin", BlobShape(1.02, 0.3, 0.0), rules) is None  # spines around it
    assert lookalike("urchin", BlobShape(1.2, 0.01, 0.0), rules) is None  # a ragged outline
    assert lookalike("sea_cucumber", smooth, rules) is None
    assert lookalike("scallop", BlobShape(1.0, 0.0, 0.6), rules) == "shell"
    assert (
        lookalike("scallop", BlobShape(1.0, 0.0, 0.6), LookalikeRules(shell_min_valve=1.0)) is None
    )
