"""The vehicle's own parts in the top camera (pure): the basket and the arm, as an image mask.

Both are body-fixed (the arm's shape comes from the manipulator's model backbone), so they are
projected with the camera's calibration and mount and painted a little wider than they are;
perception ignores what lies under the mask (the arm is white like a shell, the basket's net
and its contents look like animals).
"""

from __future__ import annotations

import cv2
import numpy as np

from shared.frames import DEFAULT_MOUNTS, arm_to_body
from shared.messages.camera import optical_to_body

BASKET_MOUTH_M = (0.20, 0.17, 0.34)  # base_link: centre of the open top (the sim's Basket)
BASKET_SIZE_M = (0.16, 0.10, 0.10)  # length (x), width (y), depth (z)
ARM_RADIUS_M = 0.03  # the 34 mm arm plus margin
GRIPPER_M = 0.06  # the fingers below the tip
GRIPPER_RADIUS_M = 0.05
HELD_RADIUS_M = 0.05  # half the window around what the gripper holds
# what the gripper may hold (the sim's largest animal is 15 cm): near the camera it looks big,
# and placed on the seabed plane it would be reported as an animal still lying there
HELD_MASK_RADIUS_M = 0.09
GRIPPER_PATCH_PX = 6


class SelfMask:
    def __init__(
        self,
        k: np.ndarray,
        width: int,
        height: int,
        camera_m: tuple[float, float, float] = DEFAULT_MOUNTS.camera_top_m,
        pitch_rad: float = DEFAULT_MOUNTS.camera_top_pitch_rad,
        basket_mouth_m: tuple[float, float, float] = BASKET_MOUTH_M,
        basket_size_m: tuple[float, float, float] = BASKET_SIZE_M,
        mount_m: tuple[float, float, float] = DEFAULT_MOUNTS.arm_mount_m,
    ) -> None:
        self.k = np.asarray(k, float).reshape(3, 3)
        self.width, self.height = int(width), int(height)
        self.camera_m = np.asarray(camera_m, float)
        self.r_body_cam = optical_to_body(pitch_rad)
        self.mount_m = mount_m
        cx, cy, cz = basket_mouth_m
        lx, ly, dz = basket_size_m
        xs, ys, zs = (cx - lx / 2, cx + lx / 2), (cy - ly / 2, cy + ly / 2), (cz - 0.02, cz + dz)
        self.basket_corners_m = np.array([(x, y, z) for x in xs for y in ys for z in zs])
        self._basket = self._paint_basket()

    def _project(self, body_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cam = (np.atleast_2d(body_m) - self.camera_m) @ self.r_body_cam
        z = np.maximum(cam[:, 2], 1e-3)
        uv = cam[:, :2] / z[:, None] * np.array([self.k[0, 0], self.k[1, 1]]) + self.k[:2, 2]
        return uv, z

    def _paint_basket(self) -> np.ndarray:
        mask = np.zeros((self.height, self.width), np.uint8)
        uv, _ = self._project(self.basket_corners_m)
        hull = cv2.convexHull(np.round(uv).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 255)
        return cv2.dilate(mask, np.ones((9, 9), np.uint8))

    def gripper_patch(
        self, image: np.ndarray, backbone_arm_m: np.ndarray | None, side: int = GRIPPER_PATCH_PX
    ) -> list[int] | None:
        """What the gripper holds, as the camera sees it: the image around the point between
        its fingers (70 % of the way from the tip to their ends), ``HELD_RADIUS_M`` across,
        resampled to ``side`` x ``side`` BGR (row-major, ints). None when out of view."""
        if backbone_arm_m is None or len(backbone_arm_m) < 2:
            return None
        pts = arm_to_body(np.asarray(backbone_arm_m, float).reshape(-1, 3), self.mount_m)
        uv, z = self._project(self._held_point(pts)[None, :])
        if z[0] < 0.05:
            return None
        r = HELD_RADIUS_M * self.k[0, 0] / z[0]
        (u, v), h, w = uv[0], image.shape[0], image.shape[1]
        x0, x1 = int(round(u - r)), int(round(u + r))
        y0, y1 = int(round(v - r)), int(round(v + r))
        if x0 < 0 or y0 < 0 or x1 > w or y1 > h or x1 - x0 < side or y1 - y0 < side:
            return None
        small = cv2.resize(image[y0:y1, x0:x1], (side, side), interpolation=cv2.INTER_AREA)
        return [int(v) for v in small.reshape(-1)]

    @staticmethod
    def _held_point(pts_body_m: np.ndarray) -> np.ndarray:
        """Between the fingers: 70 % of the way from the tip to their ends (base_link)."""
        tip = pts_body_m[-2] if len(pts_body_m) > 2 else pts_body_m[-1]
        end = pts_body_m[-1] if len(pts_body_m) > 2 else tip + np.array([0.0, 0.0, GRIPPER_M])
        return tip + 0.7 * (end - tip)

    def held_region(self, backbone_arm_m: np.ndarray | None) -> tuple[float, float, float] | None:
        """Where what the gripper may hold shows in the image: (u, v, radius) in pixels, or None.
        A detection touching it is not on the seabed (perception drops it): a held animal is
        near the camera, only partly under the mask, and placed on the seabed plane it would
        look like one still lying there."""
        if backbone_arm_m is None or len(backbone_arm_m) < 2:
            return None
        pts = arm_to_body(np.asarray(backbone_arm_m, float).reshape(-1, 3), self.mount_m)
        uv, z = self._project(self._held_point(pts)[None, :])
        if z[0] < 0.02:
            return None
        return float(uv[0, 0]), float(uv[0, 1]), float(HELD_MASK_RADIUS_M * self.k[0, 0] / z[0])

    def mask(self, backbone_arm_m: np.ndarray | None = None, holding: bool = True) -> np.ndarray:
        """uint8 (h, w), 255 where the basket or the arm (backbone in arm_mount) is."""
        mask = self._basket.copy()
        if backbone_arm_m is None or len(backbone_arm_m) < 2:
            return mask
        pts = arm_to_body(np.asarray(backbone_arm_m, float).reshape(-1, 3), self.mount_m)
        tip = pts[-1]
        pts = np.vstack([pts, tip + np.array([0.0, 0.0, GRIPPER_M])])
        uv, z = self._project(pts)
        f = self.k[0, 0]
        for i in range(len(pts) - 1):
            if z[i] < 0.02 and z[i + 1] < 0.02:
                continue
            radius = GRIPPER_RADIUS_M if i == len(pts) - 2 else ARM_RADIUS_M
            thick = int(np.clip(2 * radius * f / max(min(z[i], z[i + 1]), 0.02), 2, 4 * self.width))
            a, b = np.round(uv[i]).astype(int), np.round(uv[i + 1]).astype(int)
            cv2.line(
                mask,
                tuple(np.clip(a, -10 * self.width, 10 * self.width)),
                tuple(np.clip(b, -10 * self.width, 10 * self.width)),
                255,
                thick,
            )
        held_uv, held_z = self._project(self._held_point(pts[:-1]))
        if holding and held_z[0] > 0.02:
            r = int(np.clip(HELD_MASK_RADIUS_M * f / held_z[0], 2, 4 * self.width))
            lim = 10 * self.width
            centre = tuple(int(c) for c in np.clip(np.round(held_uv[0]), -lim, lim))
            cv2.circle(mask, centre, r, 255, -1)
        return mask
