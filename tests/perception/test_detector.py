"""The classical detector on frames rendered by the simulated camera, scored against its
ground truth (sim/camera/truth.py): precision and recall, per species, and bad input."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from services.perception.detector import ColourDetector, make_detector, seabed_m_per_px
from services.perception.selfmask import SelfMask
from shared.frames import DEFAULT_MOUNTS
from sim.camera.geometry import CameraRig, VehiclePose
from sim.camera.renderer import Renderer
from sim.world import generate
from tests.perception.dataset import frames, parked_arm, score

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


@pytest.mark.parametrize("size", [(640, 480), (1280, 720)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_a_vehicle_camera_s_frames_score_as_well(size):
    # its pixel windows are a 320 px image's: a wider frame is looked at shrunk (at full size
    # a 1280x720 frame scored precision 0.19, recall 0.18)
    data = frames(24, seed=11, width=size[0], height=size[1])
    s = score(ColourDetector(), data)
    assert s.true_pos >= 15
    assert s.precision >= MIN_PRECISION and s.recall >= MIN_RECALL, (s.precision, s.recall)
    found = [d for f in data for d in ColourDetector().detect(f.image, f.m_per_px, f.mask)]
    assert all(0 <= d.center_px[0] < size[0] and 0 <= d.center_px[1] < size[1] for d in found)


def test_pale_cream_scallops_are_found():
    # the default dive's worlds (deploy/sim.toml's [sim] table), every scallop paler than the
    # middle tint, from the search and pick altitudes: only a little warmer than the sand, they
    # broke up under the old warm thresholds (21 of 33 found; seed 1's dive never saw one)
    with open(Path(__file__).resolve().parents[2] / "deploy" / "sim.toml", "rb") as f:
        sim = tomllib.load(f)["sim"]
    world = {k: v for k, v in sim.items() if not isinstance(v, dict)}
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    arm, backbone_arm = parked_arm()
    mask = SelfMask(rig.K, 320, 240).mask(backbone_arm)
    found = []
    for seed in range(1, 11):
        sea = generate({**world, "world_seed": seed})
        renderer = Renderer(sea, rig)
        for a in sea.animals[:7]:
            if a.species != "scallop" or a.tint >= 0:
                continue
            for alt in (0.6, 0.45, 0.33):
                n = a.north_m - DEFAULT_MOUNTS.camera_top_m[0] + 0.05
                depth = sea.depth_m - DEFAULT_MOUNTS.rangefinder_m[2] - alt
                img = renderer.render(VehiclePose(n, a.east_m - 0.05, depth, yaw_rad=0.3), arm=arm)
                height = alt + DEFAULT_MOUNTS.rangefinder_m[2] - DEFAULT_MOUNTS.camera_top_m[2]
                seen = ColourDetector().detect(img, seabed_m_per_px(rig.K, height), mask)
                found.append(any(d.species == "scallop" for d in seen))
    assert len(found) >= 24
    assert sum(found) >= 0.85 * len(found), f"{sum(found)} of {len(found)}"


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


@pytest.fixture(scope="module")
def bare_sand():
    """72 frames of seabeds without animals or look-alikes (stones and the sand's light only),
    at the pick and search altitudes, the vehicle's arm parked and masked."""
    rig = CameraRig.of("top", 320, 240, math.radians(80))
    arm, backbone_arm = parked_arm()
    mask = SelfMask(rig.K, 320, 240).mask(backbone_arm)
    rng = np.random.default_rng(1)
    out = []
    for w in range(6):
        sea = generate(world_seed=w + 1, sea_cucumbers=0, urchins=0, scallops=0)
        assert not sea.animals and not sea.lookalikes
        renderer = Renderer(sea, rig)
        for k in range(12):
            alt = (0.33, 0.45, 0.6)[k % 3]
            n, e = rng.uniform(-4.0, 4.0, 2)
            depth = sea.depth_m - DEFAULT_MOUNTS.rangefinder_m[2] - alt
            pose = VehiclePose(n, e, depth, yaw_rad=float(rng.uniform(-math.pi, math.pi)))
            height = alt + DEFAULT_MOUNTS.rangefinder_m[2] - DEFAULT_MOUNTS.camera_top_m[2]
            img = renderer.render(pose, arm=arm, frame_index=k)
            out.append((img, seabed_m_per_px(rig.K, height), mask))
    return out


def test_warm_glare_on_bare_sand_is_not_a_scallop(bare_sand):
    # the sand's light makes soft warm patches the colour rule takes for shells (a dive spent
    # five closures on one); a shell's outline is sharp, the glare's is not
    soft = ColourDetector(min_edge_contrast=0.0)
    assert sum(len(soft.detect(*f)) for f in bare_sand) >= 2  # the frames do show such glare
    det = ColourDetector()
    assert [d.species for f in bare_sand for d in det.detect(*f)] == []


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
