"""Rendered sim frames with ground truth, and precision/recall of a detector on them.

Frames are drawn by the simulated camera's own renderer (sim/camera) over seeded worlds, from
the top camera at search and pick altitudes, with the arm parked over the basket as the
mission keeps it while looking; ground truth is sim/camera/truth.py's visible animals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.perception.detector import Detector, seabed_m_per_px
from services.perception.selfmask import SelfMask
from shared.frames import DEFAULT_MOUNTS, body_to_arm
from shared.kinematics import DEFAULT_GEOMETRY, backbone, inverse
from sim.camera.geometry import CameraRig, VehiclePose
from sim.camera.parts import ArmView
from sim.camera.renderer import Renderer
from sim.camera.truth import visible_animals
from sim.world import generate

PARK_BODY_M = (0.20, 0.16, 0.39)
WORLD = dict(
    patch_size_m=6.0, sea_cucumbers=6, urchins=5, scallops=5, near_start=0, stones_per_m2=1.0
)


def parked_arm() -> tuple[ArmView, np.ndarray]:
    pts = backbone(inverse(body_to_arm(np.asarray(PARK_BODY_M))), DEFAULT_GEOMETRY, 6)
    return ArmView.from_arm_frame(pts, 1.0), pts


@dataclass
class Frame:
    image: np.ndarray
    truth: list  # VisibleAnimal
    altitude_m: float
    m_per_px: float
    mask: np.ndarray
    lookalikes: list = field(default_factory=list)  # VisibleAnimal rows labelled by kind


def frames(
    n: int,
    seed: int = 0,
    width: int = 320,
    height: int = 240,
    hfov_deg: float = 80.0,
    altitudes=(0.33, 0.45, 0.6),
    world: dict | None = None,
    centre_on: str = "animals",
) -> list[Frame]:
    """``n`` frames over seeded worlds, each centred near an animal (most frames show one);
    ``world`` overrides WORLD's keys, ``centre_on="lookalikes"`` centres them near look-alikes
    (the world needs some: ``lookalikes_per_m2``, ``empty_shells_per_m2``)."""
    rng = np.random.default_rng(seed)
    rig = CameraRig.of("top", width, height, math.radians(hfov_deg))
    arm, backbone_arm = parked_arm()
    mask = SelfMask(rig.K, width, height).mask(backbone_arm)
    out = []
    per_world = 8
    for w in range(math.ceil(n / per_world)):
        sea = generate({**WORLD, **(world or {}), "world_seed": seed * 1000 + w})
        renderer = Renderer(sea, rig)
        things = sea.lookalikes if centre_on == "lookalikes" else sea.animals
        for k in range(per_world):
            if len(out) >= n:
                break
            a = things[int(rng.integers(len(things)))]
            alt = float(altitudes[int(rng.integers(len(altitudes)))])
            yaw = float(rng.uniform(-math.pi, math.pi))
            off = rng.uniform(-0.25, 0.25, 2)
            depth = sea.depth_m - DEFAULT_MOUNTS.rangefinder_m[2] - alt
            cam_n = a.north_m + off[0] - DEFAULT_MOUNTS.camera_top_m[0] * math.cos(yaw)
            cam_e = a.east_m + off[1] - DEFAULT_MOUNTS.camera_top_m[0] * math.sin(yaw)
            pose = VehiclePose(north_m=cam_n, east_m=cam_e, depth_m=depth, yaw_rad=yaw)
            img = renderer.render(pose, arm=arm, frame_index=k)
            truth = [
                v
                for v in visible_animals(sea, rig, pose)
                if v.visible_fraction > 0.4 and not _masked(v, mask)
            ]
            fakes = [
                v
                for v in visible_animals(sea, rig, pose, lookalikes=True)
                if v.visible_fraction > 0.4 and not _masked(v, mask)
            ]
            height_m = alt + DEFAULT_MOUNTS.rangefinder_m[2] - DEFAULT_MOUNTS.camera_top_m[2]
            out.append(Frame(img, truth, alt, seabed_m_per_px(rig.K, height_m), mask, fakes))
    return out


def _masked(v, mask: np.ndarray) -> bool:
    u, w = (int(round(c)) for c in v.centre_px)
    if not (0 <= u < mask.shape[1] and 0 <= w < mask.shape[0]):
        return True
    return bool(mask[w, u])


@dataclass
class Score:
    true_pos: int = 0
    false_pos: int = 0
    false_neg: int = 0
    wrong_species: int = 0

    @property
    def precision(self) -> float:
        d = self.true_pos + self.false_pos
        return self.true_pos / d if d else 1.0

    @property
    def recall(self) -> float:
        d = self.true_pos + self.false_neg
        return self.true_pos / d if d else 1.0


def score(detector: Detector, data: list[Frame], partial_ok: bool = True) -> Score:
    """A detection is right when its centre lies in a true animal's box and the species
    matches. Truncated animals at the border count only when detected (``partial_ok``)."""
    s = Score()
    for f in data:
        dets = detector.detect(f.image, f.m_per_px, f.mask)
        matched = set()
        for d in dets:
            hit = None
            for i, v in enumerate(f.truth):
                x0, y0, x1, y1 = v.bbox_px
                if i not in matched and x0 <= d.center_px[0] <= x1 and y0 <= d.center_px[1] <= y1:
                    hit = i
                    break
            if hit is None:
                s.false_pos += 1
            elif f.truth[hit].species != d.species:
                s.wrong_species += 1
                s.false_pos += 1
                matched.add(hit)
            else:
                s.true_pos += 1
                matched.add(hit)
        for i, v in enumerate(f.truth):
            if i not in matched and not (partial_ok and v.truncated):
                s.false_neg += 1
    return s
