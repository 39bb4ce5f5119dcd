"""The renderer in the paper's field conditions: suspended sand at 2 m/s, look-alikes on the
sand, buried animals showing only their exposed part."""

from __future__ import annotations

import math

import numpy as np

from sim.camera.geometry import CameraRig, VehiclePose
from sim.camera.renderer import Renderer
from sim.camera.species import animal_sprite, lookalike_sprite
from sim.world import DynamicState, generate

SIDE = CameraRig.of("side", 640, 480, math.radians(95))
TOP = CameraRig.of("top", 640, 480, math.radians(80))
BASE = dict(world_seed=4, near_start=3, start_radius_m=1.0, lookalikes_per_m2=0.0,
            empty_shells_per_m2=0.0)  # fmt: skip


def _contrast(img: np.ndarray) -> float:
    """RMS contrast of the luminance (std / mean)."""
    y = img.astype(float) @ np.array([0.114, 0.587, 0.299])
    return float(y.std() / max(y.mean(), 1e-6))


def test_a_2_mps_current_clouds_the_water_lower_contrast_and_more_particles():
    pose = VehiclePose(north_m=0.0, east_m=0.0, depth_m=9.0)  # 1 m above the seabed
    values = {}
    for current in (0.2, 2.0):
        world = generate({**BASE, "current_mps": current})
        img = Renderer(world, SIDE, noise=False, snow=False).render(pose, DynamicState(world))
        values[current] = _contrast(img)
        snowy = Renderer(world, SIDE, noise=False, snow=True).render(pose, DynamicState(world))
        values[(current, "snow")] = int(np.count_nonzero(np.abs(
            snowy.astype(int) - img.astype(int)).max(axis=2) > 30))  # fmt: skip
    assert values[2.0] < 0.7 * values[0.2], values
    assert values[(2.0, "snow")] > 2 * values[(0.2, "snow")], values


def test_lookalikes_are_drawn_and_look_like_what_they_mimic():
    world = generate({**BASE, "sea_cucumbers": 0, "urchins": 0, "scallops": 0,
                      "stones_per_m2": 0.0, "lookalikes_per_m2": 1.0,
                      "empty_shells_per_m2": 0.2, "patch_size_m": 4.0})  # fmt: skip
    assert {k.kind for k in world.lookalikes} == {"urchin_stone", "cucumber_stone", "empty_shell"}
    k = min(world.lookalikes, key=lambda k: math.hypot(k.north_m, k.east_m))
    pose = VehiclePose(north_m=k.north_m - 0.2, east_m=k.east_m, depth_m=9.35)
    r = Renderer(world, TOP, noise=False, snow=False)
    with_it = r.render(pose, DynamicState(world)).astype(int)
    gone = DynamicState(world)
    gone.grasp_lookalike(k.id)
    gone.release(50.0, 50.0)
    without = r.render(pose, gone).astype(int)
    assert np.count_nonzero(np.abs(with_it - without).max(axis=2) > 20) > 200
    for kind, rgb_like in (("urchin_stone", "dark"), ("cucumber_stone", "dark"),
                           ("empty_shell", "pale")):  # fmt: skip
        one = next(x for x in world.lookalikes if x.kind == kind)
        sprite = lookalike_sprite(one, buried=False)
        prem = sprite.levels[0]
        a = prem[..., 3] > 200
        mean = prem[..., :3][a].mean()
        assert (mean < 90) if rgb_like == "dark" else (mean > 150), (kind, mean)


def test_a_buried_animal_shows_only_its_exposed_part():
    world = generate({**BASE, "max_burial": 1.0, "sea_cucumbers": 20, "urchins": 0,
                      "scallops": 0})  # fmt: skip
    a = max(world.animals, key=lambda a: a.burial)
    assert a.burial > 0.2
    buried, dug = animal_sprite(a, buried=True), animal_sprite(a, buried=False)
    assert buried.visible_fraction < 1.0 - 0.5 * a.burial
    assert dug.visible_fraction > 0.97
    area = (buried.levels[0][..., 3] > 128).sum(), (dug.levels[0][..., 3] > 128).sum()
    assert area[0] < area[1]
