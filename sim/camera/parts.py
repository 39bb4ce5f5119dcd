"""The vehicle's own parts in view: the soft arm, its gripper (and what it holds), the basket
(and what is in it). Body-fixed, so they are projected from base_link directly; each is lit
and fogged by its own range (sim/camera/light.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from shared.frames import DEFAULT_MOUNTS, arm_to_body
from shared.kinematics import DEFAULT_GEOMETRY, backbone
from sim.camera.geometry import NEAR_M, CameraRig
from sim.camera.light import Lighting
from sim.camera.sprites import Sprite
from sim.world import Basket

SILICONE_RGB = (0.86, 0.86, 0.80)
GRIPPER_RGB = (0.95, 0.62, 0.18)
RIM_RGB = (0.10, 0.12, 0.10)
NET_RGB = (0.16, 0.30, 0.22)
FINGERS = 3
FINGER_LENGTH_M = 0.06
FINGER_WIDTH_M = 0.014
SHIFT = 4  # sub-pixel bits for cv2 drawing
AA_MAX_WIDTH_PX = 24
_LIMIT = 1 << 14  # clamp far-off-screen coordinates before drawing


@dataclass(frozen=True)
class ArmView:
    """The arm's true shape: backbone points (n, 3) in base_link from the mount to the end of
    the elongation segment and the end of the gripper (shared.kinematics.backbone's layout),
    and how far the gripper is open (0 closed .. 1 open)."""

    backbone_body_m: np.ndarray
    gripper_open: float = 1.0

    @classmethod
    def from_arm_frame(
        cls, points_arm_m: np.ndarray, gripper_open: float = 1.0, mount_m=DEFAULT_MOUNTS.arm_mount_m
    ) -> ArmView:
        pts = np.asarray(points_arm_m, float).reshape(-1, 3)
        if len(pts) < 3 or not np.all(np.isfinite(pts)):
            raise ValueError(f"arm backbone needs >= 3 finite points, got {pts.shape[0]}")
        return cls(arm_to_body(pts, mount_m), float(np.clip(gripper_open, 0.0, 1.0)))

    @classmethod
    def rest(cls) -> ArmView:
        """Hanging straight, unpressurised, gripper open."""
        g = DEFAULT_GEOMETRY
        lengths = [g.bending_length_m] * 3 + [g.elongation_min_m]
        return cls.from_arm_frame(backbone(lengths, g, points_per_segment=6), 1.0)


def _clip(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip camera-frame segments (k, 3) to z >= NEAR_M; returns a, b and the kept mask."""
    za, zb = a[:, 2:3], b[:, 2:3]
    keep = ((za >= NEAR_M) | (zb >= NEAR_M))[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        fa = np.where(za < NEAR_M, (zb - NEAR_M) / (zb - za), 1.0)
        fb = np.where(zb < NEAR_M, (za - NEAR_M) / (za - zb), 1.0)
    a2 = np.where(za < NEAR_M, b + (a - b) * fa, a)
    b2 = np.where(zb < NEAR_M, a + (b - a) * fb, b)
    return a2, b2, keep


def _px(rig: CameraRig, p: np.ndarray) -> np.ndarray:
    """Camera-frame points (k, 3) in front of the lens -> fixed-point pixels (k, 2) for cv2."""
    uv = rig.project(p) * (1 << SHIFT)
    return np.clip(uv, -_LIMIT << SHIFT, _LIMIT << SHIFT).astype(np.int64)


def tubes(
    img: np.ndarray,
    rig: CameraRig,
    lighting: Lighting,
    a: np.ndarray,
    b: np.ndarray,
    diameter_m: float,
    rgb: tuple[float, float, float],
) -> None:
    """Lit cylinders between camera-frame points a[i] and b[i] (drawn in order): a dark body
    and a lighter core."""
    a, b, keep = _clip(np.atleast_2d(a), np.atleast_2d(b))
    if not keep.any():
        return
    a, b = a[keep], b[keep]
    mid = (a + b) / 2
    rng = np.linalg.norm(mid, axis=1)
    widths = np.clip(
        diameter_m * rig.focal_px / np.maximum(mid[:, 2], NEAR_M), 1, 4 * rig.width
    ).astype(int)
    pa, pb = _px(rig, a), _px(rig, b)
    dark_rgb = tuple(v * 0.55 for v in rgb)
    for i in range(len(a)):
        r, off, width = float(rng[i]), float(mid[i, 2] / max(rng[i], 1e-6)), int(widths[i])
        p0, p1 = (int(pa[i, 0]), int(pa[i, 1])), (int(pb[i, 0]), int(pb[i, 1]))
        # antialiasing costs ~3x; it shows on thin lines, not on the wide near parts
        kind = cv2.LINE_AA if width <= AA_MAX_WIDTH_PX else cv2.LINE_8
        cv2.line(img, p0, p1, lighting.colour(dark_rgb, r, off), width, kind, SHIFT)
        if width >= 3:  # the core's edges lie inside the body: no antialiasing needed
            cv2.line(
                img, p0, p1, lighting.colour(rgb, r, off), max(width // 2, 1), cv2.LINE_8, SHIFT
            )


def draw_arm(
    img: np.ndarray, rig: CameraRig, lighting: Lighting, arm: ArmView, held: Sprite | None = None
) -> None:
    """Arm (far to near), then the gripper's fingers with the held animal between them."""
    pts = rig.body_to_camera(arm.backbone_body_m)
    body, grip_end = pts[:-1], pts[-1]
    order = np.argsort(-(body[:-1, 2] + body[1:, 2]))
    tubes(
        img,
        rig,
        lighting,
        body[:-1][order],
        body[1:][order],
        DEFAULT_GEOMETRY.diameter_m,
        SILICONE_RGB,
    )
    base = body[-1]
    axis = grip_end - base
    length = float(np.linalg.norm(axis))
    if length < 1e-6:
        return
    axis /= length
    side = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 1e-3:
        side = np.cross(axis, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(axis, side)
    spread = math.radians(6 + 34 * arm.gripper_open)
    tips = []
    for k in range(FINGERS):
        az = 2 * math.pi * k / FINGERS
        radial = side * math.cos(az) + other * math.sin(az)
        tip = base + FINGER_LENGTH_M * (axis * math.cos(spread) + radial * math.sin(spread))
        tips.append(tip)
    if held is not None:
        billboard(img, rig, lighting, held, base + axis * 0.7 * FINGER_LENGTH_M)
    tips.sort(key=lambda p: -p[2])
    tubes(
        img,
        rig,
        lighting,
        np.array([base] * len(tips)),
        np.array(tips),
        FINGER_WIDTH_M,
        GRIPPER_RGB,
    )


def billboard(
    img: np.ndarray, rig: CameraRig, lighting: Lighting, sprite: Sprite, centre_cam: np.ndarray
) -> None:
    """A sprite facing the camera at this camera-frame point (an animal in the gripper)."""
    z = float(centre_cam[2])
    if z < NEAR_M:
        return
    scale = sprite.m_per_px * rig.focal_px / z  # image px per sprite px at level 0
    level, m_per_px = sprite.level_for(1.0 / max(scale, 1e-6))
    scale = m_per_px * rig.focal_px / z
    u, v = rig.project(centre_cam)
    h, w = level.shape[:2]
    m = np.array([[scale, 0.0, u - scale * (w - 1) / 2], [0.0, scale, v - scale * (h - 1) / 2]])
    x0, y0 = max(int(u - scale * w / 2) - 1, 0), max(int(v - scale * h / 2) - 1, 0)
    x1, y1 = (
        min(int(u + scale * w / 2) + 2, img.shape[1]),
        min(int(v + scale * h / 2) + 2, img.shape[0]),
    )
    if x0 >= x1 or y0 >= y1:
        return
    m[:, 2] -= (x0, y0)
    warped = cv2.warpAffine(
        level,
        m,
        (x1 - x0, y1 - y0),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    gain, veil = lighting.surface(
        np.array(float(np.linalg.norm(centre_cam))), np.array(1.0), np.array(1.0)
    )
    blend_lit(img[y0:y1, x0:x1], warped, gain, veil)


def blend_lit(roi: np.ndarray, bgra: np.ndarray, gain: np.ndarray, veil: np.ndarray) -> None:
    """Composite a premultiplied BGRA patch lit by a constant gain/veil (BGR) into ``roi``."""
    alpha = bgra[..., 3:4].astype(np.float32) / 255.0
    lit = bgra[..., :3].astype(np.float32) * gain + veil * 255.0 * alpha
    roi[:] = np.clip(roi * (1.0 - alpha) + lit, 0, 255).astype(np.uint8)


class BasketLayer:
    """The basket as this camera sees it. Camera and basket are both on the vehicle, so the
    picture never changes: it is drawn once (on black and on white, which gives premultiplied
    colour and alpha) and composited per frame over what the basket holds."""

    def __init__(self, rig: CameraRig, lighting: Lighting, basket: Basket) -> None:
        self.rig, self.lighting, self.basket = rig, lighting, basket
        shape = (rig.height, rig.width, 3)
        on_black, on_white = np.zeros(shape, np.uint8), np.full(shape, 255, np.uint8)
        corners = rig.body_to_camera(basket.corners_m())
        self.floor = corners[4:]
        for img in (on_black, on_white):
            _draw_basket(img, rig, lighting, corners)
        cover = 255 - (on_white.astype(np.int16) - on_black).mean(axis=2)
        ys, xs = np.nonzero(cover > 0)
        self.roi: tuple[int, int, int, int] | None = None
        if len(xs):
            x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
            self.roi = (x0, y0, x1, y1)
            self.colour = on_black[y0:y1, x0:x1].copy()
            inv = np.clip(255 - cover[y0:y1, x0:x1], 0, 255).astype(np.uint8)
            self.inverse_alpha = cv2.cvtColor(inv, cv2.COLOR_GRAY2BGR)
            # what it holds shows only within its outline
            front = corners[corners[:, 2] > NEAR_M]
            hull = (
                cv2.convexHull(_px(rig, front).astype(np.int32) >> SHIFT)
                if len(front) >= 3
                else None
            )
            inside = np.zeros((rig.height, rig.width), np.uint8)
            if hull is not None:
                cv2.fillConvexPoly(inside, hull, 1)
            self.inside = inside[y0:y1, x0:x1].astype(bool)

    def draw(
        self, img: np.ndarray, contents: list[Sprite], lighting: Lighting | None = None
    ) -> None:
        """What the basket holds (on its floor), then the basket over it; ``lighting`` is
        this frame's (its exposure scales the cached picture)."""
        if self.roi is None:
            return
        lighting = lighting or self.lighting
        x0, y0, x1, y1 = self.roi
        roi = img[y0:y1, x0:x1]
        if contents:
            drawn = img.copy()
            floor = self.floor
            for i, sprite in enumerate(contents):
                f = (i + 0.5) / len(contents)
                centre = floor[0] + (floor[1] - floor[0]) * f + (floor[3] - floor[0]) * 0.5
                billboard(drawn, self.rig, lighting, sprite, centre - np.array([0.0, 0.0, 0.01]))
            np.copyto(roi, drawn[y0:y1, x0:x1], where=self.inside[..., None])
        colour = self.colour
        ratio = lighting.exposure / self.lighting.exposure
        if abs(ratio - 1.0) > 0.02:
            colour = cv2.convertScaleAbs(colour, alpha=ratio)
        roi[:] = cv2.add(cv2.multiply(roi, self.inverse_alpha, scale=1.0 / 255.0), colour)


def _draw_basket(img: np.ndarray, rig: CameraRig, lighting: Lighting, corners: np.ndarray) -> None:
    """The net sides and floor (far first), then the rim, from camera-frame corners."""
    if np.all(corners[:, 2] < NEAR_M):
        return
    faces = [(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7), (4, 5, 6, 7)]
    faces.sort(key=lambda f: -float(np.mean(corners[list(f), 2])))
    for face in faces:
        quad = corners[list(face)]
        if np.any(quad[:, 2] < NEAR_M):
            continue
        _net(img, rig, lighting, quad)
    tubes(img, rig, lighting, corners[:4], np.roll(corners[:4], -1, axis=0), 0.012, RIM_RGB)


def _net(
    img: np.ndarray, rig: CameraRig, lighting: Lighting, quad: np.ndarray, mesh_m: float = 0.025
) -> None:
    """A net face: mesh lines across the quad (camera-frame corners a, b, c, d, in front)."""
    colour = lighting.colour(NET_RGB, float(np.linalg.norm(quad.mean(axis=0))))
    a, b, c, d = quad
    starts, ends = [], []
    for u0, u1, v0, v1 in ((a, b, d, c), (a, d, b, c)):
        n = max(int(np.linalg.norm(u1 - u0) / mesh_m), 1)
        f = np.linspace(0.0, 1.0, n + 1)[:, None]
        starts.append(u0 + (u1 - u0) * f)
        ends.append(v0 + (v1 - v0) * f)
    p, q = _px(rig, np.concatenate(starts)), _px(rig, np.concatenate(ends))
    for (x0, y0), (x1, y1) in zip(p.tolist(), q.tolist(), strict=True):
        cv2.line(img, (x0, y0), (x1, y1), colour, 1, cv2.LINE_AA, SHIFT)
