"""Ground truth for a rendered frame: which animals are in view, where (pixel boxes), how far.

Uses exactly the renderer's geometry (the same decal plane and sprite outline after burial), so
a detector's boxes can be scored against it (precision/recall at an IoU). Pure; the sprite of a
candidate animal is made (and cached) on first use, as the renderer does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.camera.geometry import NEAR_M, CameraRig, VehiclePose, View, object_plane_depth
from sim.camera.species import animal_sprite, lookalike_sprite
from sim.world import DynamicState, World


@dataclass(frozen=True)
class VisibleAnimal:
    id: int
    species: str
    bbox_px: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), clipped to the image
    centre_px: tuple[float, float]  # the animal's centre (may lie outside when truncated)
    range_m: float  # camera to the animal's centre
    contrast: float  # what the water leaves of it (green transmission), 0..1
    truncated: bool  # the box was cut by the image border
    visible_fraction: float  # of its body, after burial

    @property
    def area_px(self) -> int:
        x0, y0, x1, y1 = self.bbox_px
        return (x1 - x0) * (y1 - y0)


def visible_animals(
    world: World,
    rig: CameraRig,
    pose: VehiclePose,
    state: DynamicState | None = None,
    *,
    min_size_px: int = 1,
    lookalikes: bool = False,
) -> list[VisibleAnimal]:
    """Animals on the seabed whose visible outline falls in the image, nearest first.

    ``min_size_px``: drop boxes narrower or shorter than this. Animals held or in the basket
    are not listed (they are not targets); neither are fully buried ones. ``lookalikes``: list
    the world's look-alikes (stones like animals, empty shells) instead, ``species`` their
    kind (``urchin_stone``, ``cucumber_stone``, ``empty_shell``), ``id`` their index.
    """
    state = state or DynamicState(world)
    if lookalikes:
        things = [(world.lookalikes[int(k)], n, e, y) for k, n, e, y in state.lookalike_poses()]
        rows = [(k, k.kind, n, e, y, not state.lookalike_moved(k.id)) for k, n, e, y in things]
        return _visible(world, rig, pose, rows, lookalike_sprite, min_size_px)
    animals = [(world.animals[int(i)], n, e, y) for i, n, e, y in state.seabed_poses()]
    rows = [(a, a.species, n, e, y, not state.moved(a.id)) for a, n, e, y in animals]
    return _visible(world, rig, pose, rows, animal_sprite, min_size_px)


def _visible(world, rig, pose, objects, sprite_of, min_size_px: int) -> list[VisibleAnimal]:
    """``objects``: (thing, label, north, east, yaw, buried) rows; ``sprite_of`` its sprite."""
    view = View(rig, pose)
    seabed = pose.seabed_depth_m if pose.seabed_depth_m is not None else world.depth_m
    green = world.water.attenuation_rgb_per_m[1]
    out: list[VisibleAnimal] = []
    for a, label, north, east, yaw, buried in objects:
        centre_cam = view.ned_to_camera(
            np.array([north, east, object_plane_depth(seabed, a.height_m)])
        )
        if centre_cam[2] <= NEAR_M - a.length_m or np.linalg.norm(centre_cam) > 50.0:
            continue
        sprite = sprite_of(a, buried=buried)
        hull = sprite.hull_m
        if not len(hull):
            continue
        c, s = math.cos(yaw), math.sin(yaw)
        pts = np.column_stack(
            [
                north + c * hull[:, 0] - s * hull[:, 1],
                east + s * hull[:, 0] + c * hull[:, 1],
                np.full(len(hull), object_plane_depth(seabed, a.height_m)),
            ]
        )
        cam = view.ned_to_camera(pts)
        if np.any(cam[:, 2] <= NEAR_M):
            continue
        uv = rig.project(cam)
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        cx0, cy0 = max(x0, 0), max(y0, 0)
        cx1, cy1 = min(x1, rig.width), min(y1, rig.height)
        if cx1 - cx0 < min_size_px or cy1 - cy0 < min_size_px:
            continue
        u, v = rig.project(centre_cam)
        rng = float(np.linalg.norm(centre_cam))
        out.append(
            VisibleAnimal(
                id=a.id,
                species=label,
                bbox_px=(int(cx0), int(cy0), int(cx1), int(cy1)),
                centre_px=(float(u), float(v)),
                range_m=rng,
                contrast=math.exp(-green * rng),
                truncated=bool((cx0, cy0, cx1, cy1) != (x0, y0, x1, y1)),
                visible_fraction=sprite.visible_fraction,
            )
        )
    out.sort(key=lambda v: v.range_m)
    return out


def iou(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    """Intersection over union of two boxes (x0, y0, x1, y1)."""
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0
