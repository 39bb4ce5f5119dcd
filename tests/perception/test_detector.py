"""The classical detector on frames rendered by the simulated camera, scored against its
ground truth (sim/camera/truth.py): precision and recall, per species, and bad input."""

import numpy as np
import pytest

from services.perception.detector import ColourDetector, make_detector
from tests.perception.dataset import frames, score

MIN_PRECISION = 0.85
MIN_RECALL = 0.85


@pytest.fixture(scope="module")
def data():
    return frames(48, seed=11)


def test_precision_and_recall_on_rendered_frames(data):
    s = score(ColourDetector(), data)
    print(
        f"\ncolour detector on {len(data)} frames: TP {s.true_pos} FP {s.false_pos} "
        f"(wrong species {s.wrong_species}) FN {s.false_neg}: precision {s.precision:.3f} "
        f"recall {s.recall:.3f}"
    )
    assert s.true_pos >= 30  # the frames show animals
    assert s.precision >= MIN_PRECISION and s.recall >= MIN_RECALL


def test_every_species_is_found(data):
    det = ColourDetector()
    found = {d.species for f in data for d in det.detect(f.image, f.m_per_px, f.mask)}
    assert found == {"sea_cucumber", "urchin", "scallop"}


def test_empty_sand_and_the_masked_vehicle_give_nothing(data):
    det = ColourDetector()
    sand = np.full((240, 320, 3), (90, 140, 110), np.uint8)
    assert det.detect(sand, 0.002) == []
    f = data[0]
    everything = np.full(f.mask.shape, 255, np.uint8)
    assert det.detect(f.image, f.m_per_px, everything) == []


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((10, 10), np.uint8),
        np.zeros((10, 10, 3), np.float32),
        np.zeros((10, 10, 4), np.uint8),
    ],
)
def test_bad_images_are_refused(bad):
    with pytest.raises(ValueError, match="BGR uint8"):
        ColourDetector().detect(bad)


def test_unknown_detector():
    with pytest.raises(ValueError, match="unknown detector 'yolo'"):
        make_detector("yolo")
