"""Top-down sprites of animals and stones: premultiplied BGRA images in the object's own frame,
with a mip pyramid, the outline of the visible body (for ground truth) and partial burial.

Object frame: x along the long axis (the world's ``yaw_rad`` direction), y to its right, in
metres, origin at the object's centre. Sprite column = x, row = y. Painters in
sim/camera/species.py fill a ``Canvas``; ``finish`` adds burial, the contact shadow and the
pyramid. Everything is seeded by the object's ``look_seed``: the same world gives the same
pixels in every process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

LIGHT = np.array([-0.25, -0.3, 0.92]) / np.linalg.norm([-0.25, -0.3, 0.92])  # lamp, near the lens
MIN_LEVEL_PX = 6


@dataclass
class Canvas:
    """Work arrays of one sprite: local coordinates, height (m), colour (RGB 0..1), body mask."""

    m_per_px: float
    x: np.ndarray  # (h, w) metres along the object's x
    y: np.ndarray
    height: np.ndarray
    rgb: np.ndarray  # (h, w, 3) float32
    body: np.ndarray  # (h, w) float32 0..1 coverage of the body
    rng: np.random.Generator

    @classmethod
    def make(
        cls, half_x_m: float, half_y_m: float, margin_m: float, m_per_px: float, seed: int
    ) -> Canvas:
        w = int(math.ceil(2 * (half_x_m + margin_m) / m_per_px)) | 1
        h = int(math.ceil(2 * (half_y_m + margin_m) / m_per_px)) | 1
        xs = (np.arange(w, dtype=np.float32) - (w - 1) / 2) * m_per_px
        ys = (np.arange(h, dtype=np.float32) - (h - 1) / 2) * m_per_px
        x, y = np.meshgrid(xs, ys)
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 23])))
        return cls(
            m_per_px,
            x,
            y,
            np.zeros((h, w), np.float32),
            np.zeros((h, w, 3), np.float32),
            np.zeros((h, w), np.float32),
            rng,
        )

    @property
    def shape(self) -> tuple[int, int]:
        return self.body.shape  # type: ignore[return-value]

    def to_px(self, x_m: float, y_m: float) -> tuple[float, float]:
        h, w = self.shape
        return x_m / self.m_per_px + (w - 1) / 2, y_m / self.m_per_px + (h - 1) / 2

    def noise(self, size_m: float) -> np.ndarray:
        """Smooth noise in -1..1 with blobs about ``size_m`` across."""
        sigma = max(size_m / self.m_per_px / 2, 0.5)
        n = cv2.GaussianBlur(self.rng.standard_normal(self.shape).astype(np.float32), (0, 0), sigma)
        peak = float(np.abs(n).max())
        return n / peak if peak > 0 else n

    def shading(self, gloss: float = 0.25, sharpness: float = 24.0) -> np.ndarray:
        """Lambert + wet highlight of the height field under the lamp (h, w) float32."""
        gy, gx = np.gradient(self.height, self.m_per_px)
        norm = np.sqrt(gx * gx + gy * gy + 1.0)
        ndotl = (-gx * LIGHT[0] - gy * LIGHT[1] + LIGHT[2]) / norm
        ndotl = np.clip(ndotl, 0.0, 1.0)
        return (0.25 + 0.75 * ndotl + gloss * ndotl**sharpness).astype(np.float32)


@dataclass
class Sprite:
    m_per_px: float
    levels: list[np.ndarray]  # premultiplied BGRA uint8, level i has 2^i x the pixel size
    hull_m: np.ndarray  # (k, 2) outline of the visible body, object frame (m); empty if hidden
    visible_fraction: float  # of the body, after burial

    @property
    def size_m(self) -> tuple[float, float]:
        h, w = self.levels[0].shape[:2]
        return w * self.m_per_px, h * self.m_per_px

    def level_for(self, px_per_image_px: float) -> tuple[np.ndarray, float]:
        """The pyramid level for a sprite shown at this many sprite pixels per image pixel."""
        level = 0 if px_per_image_px <= 1.5 else int(math.log2(px_per_image_px / 1.5)) + 1
        level = min(level, len(self.levels) - 1)
        return self.levels[level], self.m_per_px * 2**level


def bury(canvas: Canvas, burial: float) -> np.ndarray:
    """How much sand covers each pixel (0..1): the lowest parts first, with a ragged edge, so
    that about ``burial`` of the body is hidden."""
    inside = canvas.body > 0.5
    if burial <= 0.01 or not inside.any():
        return np.zeros(canvas.shape, np.float32)
    top = float(canvas.height[inside].max()) or 1.0
    score = 0.7 * (1.0 - canvas.height / top) + 0.3 * (0.5 + 0.5 * canvas.noise(0.015))
    t = float(np.quantile(score[inside], 1.0 - min(burial, 0.98)))
    return np.clip((score - t) / 0.06 + 0.5, 0.0, 1.0).astype(np.float32)


def finish(canvas: Canvas, burial: float, shadow: float = 0.5) -> Sprite:
    """Colour x shading, burial, contact shadow, pyramid and the visible outline."""
    cover = bury(canvas, burial)
    body_a = canvas.body * (1.0 - cover)
    sigma = max(0.004 / canvas.m_per_px, 1.0)
    shade_a = cv2.GaussianBlur(canvas.body, (0, 0), sigma) * shadow * (1.0 - min(burial, 1.0))
    shade_a = np.roll(shade_a, (1, 1), axis=(0, 1))
    alpha = body_a + shade_a * (1.0 - body_a)
    bgr = np.clip(canvas.rgb[..., ::-1] * canvas.shading()[..., None], 0.0, 1.0)
    prem = bgr * body_a[..., None]  # the shadow is black: it adds alpha, not colour
    img = np.dstack([prem, alpha[..., None]])
    base = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
    levels = [base]
    while min(levels[-1].shape[:2]) > MIN_LEVEL_PX * 2:
        levels.append(cv2.pyrDown(levels[-1]))
    visible = body_a > 0.5
    total = float((canvas.body > 0.5).sum())
    return Sprite(
        canvas.m_per_px,
        levels,
        _outline_m(canvas, visible),
        float(visible.sum()) / total if total else 0.0,
    )


def _outline_m(canvas: Canvas, mask: np.ndarray) -> np.ndarray:
    if not mask.any():
        return np.zeros((0, 2))
    contours, _ = cv2.findContours(
        mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
    )
    pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.float32)
    hull = cv2.convexHull(pts).reshape(-1, 2).astype(float)
    h, w = canvas.shape
    return np.column_stack(
        [(hull[:, 0] - (w - 1) / 2) * canvas.m_per_px, (hull[:, 1] - (h - 1) / 2) * canvas.m_per_px]
    )
