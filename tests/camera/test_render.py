"""The renderer: deterministic, ground truth where the pixels are, species that look apart,
the published pinhole model, lamps and turbidity, the arm, gripper and basket."""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
import pytest

from shared.frames import DEFAULT_MOUNTS, arm_to_body, body_to_ned
from shared.kinematics import backbone
from shared.messages.camera import optical_to_body
from sim.camera.geometry import CameraRig, VehiclePose, pose_framing
from sim.camera.parts import ArmView
from sim.camera.renderer import Renderer, encode_jpeg
from sim.camera.truth import iou, visible_animals
from sim.world import DynamicState, generate

W, H = 640, 480
TOP = CameraRig.of("top", W, H, math.radians(80))
SIDE = CameraRig.of("side", W, H, math.radians(95))


def lone(species: str, seed: int = 5, **extra):
    """A world with one animal of this species near the start, no stones."""
    counts = {"sea_cucumbers": 0, "urchins": 0, "scallops": 0}
    counts[
        {"sea_cucumber": "sea_cucumbers", "urchin": "urchins", "scallop": "scallops"}[species]
    ] = 1
    return generate(
        {
            "world_seed": seed,
            "stones_per_m2": 0.0,
            "near_start": 1,
            "max_burial": 0.0,
            **counts,
            **extra,
        }
    )


def away(world) -> DynamicState:
    """The state with animal 0 carried off far out of view (it lies on the sand there)."""
    s = DynamicState(world)
    s.grasp(0)
    s.release(50.0, 50.0)
    return s


def clean(world, rig) -> Renderer:
    return Renderer(world, rig, noise=False, snow=False)


def body_mask(r: Renderer, pose, world) -> np.ndarray:
    """Pixels that change when the animal is there (its body and contact shadow)."""
    with_it = r.render(pose, DynamicState(world)).astype(int)
    without = r.render(pose, away(world)).astype(int)
    return np.abs(with_it - without).sum(axis=2) > 24


@pytest.fixture(scope="module")
def busy():
    world = generate({"world_seed": 9})
    return world, Renderer(world, TOP), Renderer(world, SIDE)


def test_the_same_scene_gives_the_same_pixels(busy):
    world, top, _ = busy
    pose = pose_framing(TOP, world.animals[0].north_m, world.animals[0].east_m, world.depth_m)
    a = top.render(pose, None, ArmView.rest(), 3)
    assert np.array_equal(a, top.render(pose, None, ArmView.rest(), 3))
    assert np.array_equal(a, Renderer(world, TOP).render(pose, None, ArmView.rest(), 3))
    b = top.render(pose, None, ArmView.rest(), 4)  # only noise and marine snow differ
    assert 0 < np.abs(a.astype(int) - b).mean() < 6


@pytest.mark.parametrize("species", ["sea_cucumber", "urchin", "scallop"])
def test_ground_truth_boxes_the_rendered_animal(species):
    world = lone(species)
    a = world.animals[0]
    r = clean(world, TOP)
    pose = pose_framing(TOP, a.north_m + 0.05, a.east_m - 0.03, world.depth_m, 0.5, 0.4)
    truth = visible_animals(world, TOP, pose)
    assert [v.id for v in truth] == [0] and truth[0].species == species
    ys, xs = np.nonzero(body_mask(r, pose, world))
    drawn = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    assert iou(drawn, truth[0].bbox_px) > 0.8, (drawn, truth[0].bbox_px)
    assert not truth[0].truncated and truth[0].area_px > 1500


def test_the_published_calibration_places_the_animal(busy):
    """Perception's way: K of the calibration, the mount of shared/frames.py, the true pose."""
    world, _top, _ = busy
    a = world.animals[2]
    pose = VehiclePose(
        north_m=a.north_m - 0.25, east_m=a.east_m + 0.1, depth_m=world.depth_m - 0.45, yaw_rad=0.3
    )
    k = np.array(TOP.calibration.K).reshape(3, 3)
    cam_ned = body_to_ned(
        np.array(DEFAULT_MOUNTS.camera_top_m), (pose.north_m, pose.east_m, pose.depth_m), 0, 0, 0.3
    )
    r_ned_cam = body_to_ned(
        optical_to_body(DEFAULT_MOUNTS.camera_top_pitch_rad).T, (0, 0, 0), 0, 0, 0.3
    ).T
    centre = np.array([a.north_m, a.east_m, world.depth_m - a.height_m / 2])
    x = k @ (r_ned_cam.T @ (centre - cam_ned))
    truth = {v.id: v for v in visible_animals(world, TOP, pose)}
    assert np.allclose(truth[a.id].centre_px, x[:2] / x[2], atol=1e-6)


def test_species_look_apart():
    looks = {}
    for species in ("sea_cucumber", "urchin", "scallop"):
        world = lone(species)
        a = world.animals[0]
        r = clean(world, TOP)
        pose = pose_framing(TOP, a.north_m, a.east_m, world.depth_m, 0.5, 0.0)
        img = r.render(pose, DynamicState(world)).astype(float)
        mask = body_mask(r, pose, world)
        inner = cv2.erode(mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        sand = img[
            ~cv2.dilate(mask.astype(np.uint8), np.ones((31, 31), np.uint8)).astype(bool)
        ].mean(axis=0)
        body = img[inner].mean(axis=0)
        (w, h) = cv2.minAreaRect(np.column_stack(np.nonzero(inner))[:, ::-1].astype(np.float32))[1]
        texture = float(
            cv2.Laplacian(cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_BGR2GRAY), cv2.CV_64F)[
                inner
            ].std()
        )
        looks[species] = {
            "body": body,
            "sand": sand,
            "aspect": max(w, h) / min(w, h),
            "texture": texture,
        }
    cu, ur, sc = looks["sea_cucumber"], looks["urchin"], looks["scallop"]
    assert cu["body"].mean() < 0.55 * cu["sand"].mean()  # dark
    assert cu["aspect"] > 2.0  # elongated
    assert ur["body"].mean() < 0.7 * ur["sand"].mean()  # dark
    b, g, r = ur["body"]
    assert r > g and b > g  # purple: red and blue over green
    assert ur["aspect"] < 1.3  # round
    assert sc["body"].mean() > 1.15 * sc["sand"].mean()  # light
    assert sc["aspect"] < 1.4
    assert cu["texture"] > 4 and sc["texture"] > 4  # warts, ribs: not flat blobs


def test_lamps_light_the_middle_and_turbidity_hides_the_far(busy):
    world = generate(
        {"world_seed": 2, "sea_cucumbers": 0, "urchins": 0, "scallops": 0, "stones_per_m2": 0}
    )
    img = (
        clean(world, TOP)
        .render(VehiclePose(depth_m=world.depth_m - 0.5))
        .astype(float)
        .mean(axis=2)
    )
    centre, corner = img[200:280, 280:360].mean(), img[:60, :80].mean()
    assert centre > 1.4 * corner

    def contrast(turbidity: float) -> float:
        """Scallop against the sand around its box, ~2.4 m ahead of the side camera."""
        w = lone("scallop", turbidity=turbidity)
        a = w.animals[0]
        pose = pose_framing(SIDE, a.north_m, a.east_m, w.depth_m, 1.2, 0.0)
        x0, y0, x1, y1 = visible_animals(w, SIDE, pose)[0].bbox_px
        img = clean(w, SIDE).render(pose, DynamicState(w)).astype(float).mean(axis=2)
        ring = img[y0 - 8 : y1 + 8, x0 - 8 : x1 + 8].copy()
        ring[8:-8, 8:-8] = np.nan
        return abs(float(img[y0:y1, x0:x1].mean() - np.nanmean(ring)))

    assert contrast(0.5) > 2 * contrast(3.0)


def test_the_side_camera_sees_water_above_the_seabed(busy):
    world, _, side = busy
    img = side.render(VehiclePose(depth_m=world.depth_m - 0.5), None, None, 0).astype(float)
    grey = img.mean(axis=2)
    assert grey[:40].std() < 5 < grey[-120:].std()  # plain water up, textured sand down
    assert img[:40, :, 1].mean() > img[:40, :, 2].mean()  # green-blue water, little red


def test_the_arm_hangs_where_the_kinematics_put_it():
    world = lone("urchin")
    r = clean(world, TOP)
    pose = VehiclePose(north_m=-3.0, east_m=-3.0, depth_m=world.depth_m - 0.5)
    lengths = [0.13, 0.10, 0.10, 0.10]  # bent: the tip swings off the axis
    arm = ArmView.from_arm_frame(backbone(lengths, points_per_segment=8), gripper_open=0.8)
    with_arm = r.render(pose, None, arm).astype(int)
    without = r.render(pose, None, None).astype(int)
    changed = np.abs(with_arm - without).sum(axis=2) > 30
    grip_end = TOP.project(
        TOP.body_to_camera(arm_to_body(backbone(lengths, points_per_segment=8)[-1]))
    )
    u, v = (int(round(c)) for c in grip_end)
    assert changed[v - 3 : v + 4, u - 3 : u + 4].any()
    assert (
        changed[H // 2 :].sum() > 20 * changed[: H // 4].sum()
    )  # it hangs below the mount, bottom half


def test_a_held_animal_shows_at_the_gripper_and_collected_ones_in_the_basket():
    world = lone("scallop")
    r = clean(world, TOP)
    pose = VehiclePose(north_m=-3.0, east_m=-3.0, depth_m=world.depth_m - 0.5)
    arm = ArmView.rest()
    held = DynamicState(world)
    held.grasp(0)
    empty = away(world)
    diff = (
        np.abs(r.render(pose, held, arm).astype(int) - r.render(pose, empty, arm)).sum(axis=2) > 30
    )
    ys, xs = np.nonzero(diff)
    grip = TOP.project(TOP.body_to_camera(arm.backbone_body_m[-2]))
    assert len(xs) > 200 and abs(xs.mean() - grip[0]) < 40 and abs(ys.mean() - grip[1]) < 60
    basket = DynamicState(world)
    basket.grasp(0)
    basket.drop_in_basket()
    diff = (
        np.abs(r.render(pose, basket, None).astype(int) - r.render(pose, empty, None)).sum(axis=2)
        > 30
    )
    x0, y0, x1, y1 = r.basket.roi
    assert diff.sum() > 100 and diff[y0:y1, x0:x1].sum() == diff.sum()


def test_buried_animals_show_less_of_themselves():
    world = generate({"world_seed": 13, "stones_per_m2": 0.0})
    seen = {v.id: v for v in visible_animals(world, TOP, VehiclePose(depth_m=world.depth_m - 0.5))}
    buried = [a for a in world.animals if a.burial > 0.3]
    assert buried
    for a in buried:
        pose = pose_framing(TOP, a.north_m, a.east_m, world.depth_m)
        seen = {v.id: v for v in visible_animals(world, TOP, pose)}
        assert seen[a.id].visible_fraction < 0.85


def test_render_and_encode_are_fast_enough_for_the_sim_stack(busy):
    world, top, side = busy
    pose = pose_framing(TOP, world.animals[0].north_m, world.animals[0].east_m, world.depth_m)
    times = []
    for i in range(15):
        t0 = time.perf_counter()
        encode_jpeg(top.render(pose, None, ArmView.rest(), i))
        encode_jpeg(side.render(pose, None, None, i))
        times.append(time.perf_counter() - t0)
    # ~15 ms for both on an idle core here (tests/bench/camera.py measures it); this only
    # catches a renderer gone badly wrong, even on a loaded 2-core machine
    assert float(np.median(times)) < 0.5
