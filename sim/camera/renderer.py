"""Render one camera's view of the seeded world: seabed, stones, animals, basket, arm, water.

Per frame: one homography warp of the repeated sand tile, a small warp per visible stone/animal
sprite (premultiplied, alpha-composited; objects a few pixels across are drawn as dots), the
light/turbidity maps from a coarse ray grid, then the body-fixed parts, marine snow and sensor
noise. Sprites and sand are made once (cached); the per-frame work is a few OpenCV calls.

``render`` is deterministic: the same world, rig, pose, state, arm and frame index give the
same pixels. ``encode_jpeg`` is the JPEG the simulated camera sends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from sim.camera.geometry import (
    NEAR_M,
    CameraRig,
    VehiclePose,
    View,
    object_plane_depth,
    sprite_to_plane,
)
from sim.camera.light import GRID_PX, Lighting, LightMaps
from sim.camera.parts import ArmView, BasketLayer, draw_arm
from sim.camera.species import (
    DOT_RGB,
    animal_sprite,
    lookalike_sprite,
    stone_rgb,
    stone_sprite,
)
from sim.camera.sprites import Sprite
from sim.camera.textures import PATCH_M_PER_PX, PATCH_TILE_PX, TILE_M_PER_PX, TILE_PX, SandTexture
from sim.world import DynamicState, World

NOISE_PAD = 32
NOISE_SIGMA = 2.2
MAX_RANGE_M = 12.0
MIN_CONTRAST = 0.02  # beyond the range where the water leaves this much, nothing is drawn
# objects smaller than this on screen (radius, px) are drawn as dots; stones sooner than animals
DOT_RADIUS_PX = {"stone": 6.0, "animal": 4.0, "lookalike": 4.0}
MAX_CANVAS_PX = 4096
EXPOSURE_RANGE_M = {"top": 0.4, "side": 1.3}


@dataclass(frozen=True)
class Placed:
    """One object in view: where it is, how far, how big on screen."""

    kind: str  # "stone", "animal" or "lookalike"
    index: int  # into world.stones / world.animals / world.lookalikes
    north_m: float
    east_m: float
    yaw_rad: float
    height_m: float
    range_m: float
    radius_px: float
    u: float
    v: float
    incidence: float  # the NED down component of the ray to it


class Renderer:
    def __init__(
        self,
        world: World,
        rig: CameraRig,
        *,
        noise: bool = True,
        snow: bool = True,
        exposure_range_m: float | None = None,
    ) -> None:
        self.world, self.rig = world, rig
        self.sand = SandTexture.cached(world.sand)
        self.rays, _, _ = rig.pixel_rays(GRID_PX)
        self.light_maps = LightMaps(self.rays, rig.width, rig.height)
        self.lighting = Lighting.for_range(
            world.water, exposure_range_m or EXPOSURE_RANGE_M.get(rig.name, 0.6)
        )
        self.max_range_m = min(
            MAX_RANGE_M, math.log(1 / MIN_CONTRAST) / min(world.water.attenuation_rgb_per_m)
        )
        self.noise, self.snow = noise, snow
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([world.seed, 31])))
        grain = rng.normal(8.0, NOISE_SIGMA, (rig.height + NOISE_PAD, rig.width + NOISE_PAD, 3))
        self._grain = np.clip(grain, 0, 16).astype(np.uint8)
        self._stones = np.array(
            [(s.north_m, s.east_m, s.radius_m, s.height_m, s.yaw_rad) for s in world.stones], float
        ).reshape(-1, 5)
        self._grid_size = (self.rays.shape[1], self.rays.shape[0])
        self.basket = BasketLayer(rig, self.lighting, world.basket)

    # -- the frame ------------------------------------------------------------------------
    def render(
        self,
        pose: VehiclePose,
        state: DynamicState | None = None,
        arm: ArmView | None = None,
        frame_index: int = 0,
    ) -> np.ndarray:
        """The BGR image (h, w, 3) uint8 of this camera at this pose."""
        view = View(self.rig, pose)
        seabed = pose.seabed_depth_m if pose.seabed_depth_m is not None else self.world.depth_m
        state = state or DynamicState(self.world)
        ranges, down = view.plane_ranges(self.rays, seabed)
        img = self._seabed(view, seabed, ranges, down)
        for obj in self.visible_objects(view, seabed, state):
            if obj.radius_px < DOT_RADIUS_PX[obj.kind]:
                self._dot(img, obj)
            else:
                self._decal(img, view, seabed, obj, self._sprite(obj, state))
        gain8, veil8, lighting = self.light_maps.maps(
            self.lighting, ranges, down, self._patches(view, seabed)
        )
        img = cv2.add(cv2.multiply(img, gain8, scale=1.0 / 128.0), veil8)
        contents = [animal_sprite(self.world.animals[i], buried=False) for i in state.in_basket()]
        contents += [
            lookalike_sprite(self.world.lookalikes[i], buried=False)
            for i in state.lookalikes_in_basket()
        ]
        self.basket.draw(img, contents, lighting)
        if arm is not None:
            draw_arm(img, self.rig, lighting, arm, self._held_sprite(state))
        rng = np.random.Generator(
            np.random.PCG64(np.random.SeedSequence([self.world.seed, 37, frame_index]))
        )
        if self.snow:
            self._marine_snow(img, rng)
        if self.noise:
            dy, dx = (int(v) for v in rng.integers(0, NOISE_PAD, 2))
            grain = self._grain[dy : dy + self.rig.height, dx : dx + self.rig.width]
            img = cv2.subtract(cv2.add(img, grain), 8)
        return img

    def _seabed(
        self, view: View, seabed: float, ranges: np.ndarray, down: np.ndarray
    ) -> np.ndarray:
        """The sand, warped from canvases anchored at a tile corner under each band of rows;
        bands that see the seabed from farther sample coarser pyramid levels."""
        w, h = self.rig.width, self.rig.height
        img = np.zeros((h, w, 3), np.uint8)
        rows_seen = (ranges < self.max_range_m).any(axis=1)
        if not rows_seen.any():
            return img
        # where each grid ray meets the seabed, no farther than max range (rays that miss it
        # count at max range: they bound the far side of the footprint)
        rays_ned = self.rays @ view.R_ned_cam.T
        reach = np.where(
            np.isfinite(ranges), np.minimum(ranges, self.max_range_m), self.max_range_m
        )
        hits = view.position_ned[:2] + rays_ned[..., :2] * reach[..., None]
        period = TILE_PX * TILE_M_PER_PX
        plane = view.plane_homography(seabed)
        for level, r0, r1 in self._bands(ranges, down, rows_seen):
            # the band's footprint spans its grid rows and the next (the grid brackets pixels)
            band = hits[r0 : min(r1 + 1, hits.shape[0])].reshape(-1, 2)
            lo, hi = band.min(axis=0), band.max(axis=0)
            n0, e0 = (math.floor(v / period) * period for v in lo)
            m_per_px = TILE_M_PER_PX * 2**level
            span_px = int(math.ceil(float(max(hi[0] - n0, hi[1] - e0)) / m_per_px)) + 2
            canvas = self.sand.canvas(level, min(span_px, MAX_CANVAS_PX))
            # canvas x = east, canvas y = north; the band starts at image row y0
            y0, y1 = r0 * GRID_PX, min(r1 * GRID_PX, h)
            tile_to_plane = np.array([[0.0, m_per_px, n0], [m_per_px, 0.0, e0], [0.0, 0.0, 1.0]])
            shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
            m = shift @ plane @ tile_to_plane
            # OpenCV's warp is about twice as fast given the inverse map than inverting itself
            cv2.warpPerspective(
                canvas,
                np.linalg.inv(m),
                (w, y1 - y0),
                dst=img[y0:y1],
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REPLICATE,
            )
        return img

    def _bands(
        self, ranges: np.ndarray, down: np.ndarray, rows_seen: np.ndarray
    ) -> list[tuple[int, int, int]]:
        """(level, first grid row, end grid row) of runs of rows that share a pyramid level."""
        mid = ranges.shape[1] // 2
        gsd = ranges[:, mid] / self.rig.focal_px / np.sqrt(np.maximum(down[:, mid], 0.05))
        first = max(int(np.argmax(rows_seen)) - 1, 0)
        bands: list[tuple[int, int, int]] = []
        for row in range(first, ranges.shape[0]):
            level = self.sand.level_for(float(gsd[row]))[0]
            if bands and bands[-1][0] == level:
                bands[-1] = (level, bands[-1][1], row + 1)
            else:
                bands.append((level, row, row + 1))
        return bands

    def _patches(self, view: View, seabed: float) -> np.ndarray:
        """Low-frequency seabed brightness on the light grid (128 = 1)."""
        period = PATCH_TILE_PX * PATCH_M_PER_PX
        n0 = math.floor(view.position_ned[0] / period) * period
        e0 = math.floor(view.position_ned[1] / period) * period
        tile_to_plane = np.array(
            [[0.0, PATCH_M_PER_PX, n0], [PATCH_M_PER_PX, 0.0, e0], [0.0, 0.0, 1.0]]
        )
        grid = np.diag([1.0 / GRID_PX, 1.0 / GRID_PX, 1.0])
        m = grid @ view.plane_homography(seabed) @ tile_to_plane
        return cv2.warpPerspective(
            self.sand.patches,
            np.linalg.inv(m),
            self._grid_size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_WRAP,
        )

    # -- objects on the seabed --------------------------------------------------------------
    def visible_objects(self, view: View, seabed: float, state: DynamicState) -> list[Placed]:
        """Stones and animals on the seabed that reach into the image, far to near."""
        world = self.world
        out = self._in_view(view, seabed, "stone", np.arange(len(self._stones)), self._stones)
        for kind, poses, things in (
            ("animal", state.seabed_poses(), world.animals),
            ("lookalike", state.lookalike_poses(), world.lookalikes),
        ):
            if len(poses):
                ids = poses[:, 0].astype(int)
                rows = np.array(
                    [
                        (n, e, things[i].length_m / 2, things[i].height_m, yaw)
                        for i, (_, n, e, yaw) in zip(ids, poses, strict=True)
                    ],
                    float,
                )
                out += self._in_view(view, seabed, kind, ids, rows)
        out.sort(key=lambda p: (-p.range_m, p.kind))
        return out

    def _in_view(
        self, view: View, seabed: float, kind: str, ids: np.ndarray, rows: np.ndarray
    ) -> list[Placed]:
        """The objects (rows: north, east, radius, height, yaw) whose footprint reaches the image."""
        if not len(rows):
            return []
        pts = np.column_stack([rows[:, 0], rows[:, 1], seabed - 0.5 * rows[:, 3]])
        rel = pts - view.position_ned
        dist = np.linalg.norm(rel, axis=1)
        cam = rel @ view.R_ned_cam
        z = cam[:, 2]
        k = self.rig.K
        zc = np.maximum(z, NEAR_M)
        u = cam[:, 0] / zc * k[0, 0] + k[0, 2]
        v = cam[:, 1] / zc * k[1, 1] + k[1, 2]
        rad = rows[:, 2] * k[0, 0] / zc
        margin = 1.5 * rad + 2
        ok = (z > NEAR_M + rows[:, 2] * 0.5) & (dist < self.max_range_m + rows[:, 2])
        ok &= (
            (u > -margin)
            & (u < self.rig.width + margin)
            & (v > -margin)
            & (v < self.rig.height + margin)
        )
        incidence = rel[:, 2] / np.maximum(dist, 1e-6)
        return [
            Placed(
                kind,
                int(ids[i]),
                float(rows[i, 0]),
                float(rows[i, 1]),
                float(rows[i, 4]),
                float(rows[i, 3]),
                float(dist[i]),
                float(rad[i]),
                float(u[i]),
                float(v[i]),
                float(incidence[i]),
            )
            for i in np.flatnonzero(ok)
        ]

    def _sprite(self, obj: Placed, state: DynamicState) -> Sprite:
        if obj.kind == "stone":
            return stone_sprite(self.world.stones[obj.index])
        if obj.kind == "lookalike":
            return lookalike_sprite(
                self.world.lookalikes[obj.index], buried=not state.lookalike_moved(obj.index)
            )
        return animal_sprite(self.world.animals[obj.index], buried=not state.moved(obj.index))

    def _held_sprite(self, state: DynamicState) -> Sprite | None:
        held, fake = state.held(), state.held_lookalike()
        if held is not None:
            return animal_sprite(self.world.animals[held], buried=False)
        if fake is not None:
            return lookalike_sprite(self.world.lookalikes[fake], buried=False)
        return None

    def _dot(self, img: np.ndarray, obj: Placed) -> None:
        if obj.kind == "stone":
            rgb = stone_rgb(self.world.stones[obj.index])
        elif obj.kind == "lookalike":
            rgb = DOT_RGB[self.world.lookalikes[obj.index].mimics]
        else:
            rgb = DOT_RGB[self.world.animals[obj.index].species]
        colour = tuple(255.0 * c for c in rgb[::-1])
        axes = (
            max(int(obj.radius_px * 16), 8),
            max(int(obj.radius_px * max(obj.incidence, 0.2) * 16), 8),
        )
        cv2.ellipse(
            img, (int(obj.u * 16), int(obj.v * 16)), axes, 0, 0, 360, colour, -1, cv2.LINE_AA, 4
        )

    def _decal(
        self, img: np.ndarray, view: View, seabed: float, obj: Placed, sprite: Sprite
    ) -> None:
        # sprite pixels per image pixel: the across-ray scale, stretched where the view is oblique
        across = obj.range_m / self.rig.focal_px
        level, m_per_px = sprite.level_for(
            across / sprite.m_per_px / math.sqrt(max(obj.incidence, 0.1))
        )
        plane = view.plane_homography(object_plane_depth(seabed, obj.height_m))
        h, w = level.shape[:2]
        m = plane @ sprite_to_plane(obj.north_m, obj.east_m, obj.yaw_rad, m_per_px, (h, w))
        corners = (
            np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], float) @ m.T
        )
        if np.any(corners[:, 2] <= NEAR_M):
            return
        uv = corners[:, :2] / corners[:, 2:3]
        x0, y0 = (max(int(math.floor(c)) - 1, 0) for c in uv.min(axis=0))
        x1 = min(int(math.ceil(float(uv[:, 0].max()))) + 2, self.rig.width)
        y1 = min(int(math.ceil(float(uv[:, 1].max()))) + 2, self.rig.height)
        if x0 >= x1 or y0 >= y1:
            return
        m[0] -= x0 * m[2]
        m[1] -= y0 * m[2]
        patch = cv2.warpPerspective(
            level,
            np.linalg.inv(m),
            (x1 - x0, y1 - y0),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        roi = img[y0:y1, x0:x1]
        inv = cv2.cvtColor(255 - patch[..., 3], cv2.COLOR_GRAY2BGR)
        roi[:] = cv2.add(cv2.multiply(roi, inv, scale=1.0 / 255.0), patch[..., :3])

    # -- the water ----------------------------------------------------------------------------
    def _marine_snow(self, img: np.ndarray, rng: np.random.Generator) -> None:
        """Particles lit by the lamps: near ones big and bright, far ones faint."""
        water = self.world.water
        for _ in range(int(rng.poisson(water.snow_per_frame))):
            r = float(rng.uniform(0.12, 2.0))
            u, v = float(rng.uniform(0, self.rig.width)), float(rng.uniform(0, self.rig.height))
            size = max(0.0015 * self.rig.focal_px / r, 0.6)
            g = min(
                self.lighting.exposure
                * water.lamp
                * 0.35
                / (r * r)
                * math.exp(-2 * water.attenuation_rgb_per_m[1] * r),
                1.0,
            )
            colour = (200 * g + 30, 225 * g + 25, 215 * g + 25)
            cv2.circle(
                img, (int(u * 16), int(v * 16)), max(int(size * 16), 8), colour, -1, cv2.LINE_AA, 4
            )


def encode_jpeg(img: np.ndarray, quality: int = 85) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()
