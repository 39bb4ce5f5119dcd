"""Seabed sand: a seamless (periodic) texture tile and its pyramid, made once per world.

The tile is repeated into a canvas a few tiles wide (``canvas``, made once per level and view
size) and sampled through the seabed homography anchored at a tile corner near the view, so the
sand is endless and never re-rendered, and OpenCV never takes its slow wrap-around path; the
pyramid level is picked by the ground sampling of the view (no shimmering far away).
Low-frequency "patches" vary the sand over metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np
import scipy.fft

from sim.world import Sand

TILE_PX = 1024
TILE_M_PER_PX = 0.001  # 1 mm: the top camera at 0.3 m sees ~0.8 mm per pixel
PATCH_TILE_PX = 128
PATCH_M_PER_PX = 0.125  # the low-frequency map repeats every 16 m


def periodic_noise(rng: np.random.Generator, size: int, lo_px: float, hi_px: float) -> np.ndarray:
    """Seamless band-limited noise (size x size, float32, zero mean, unit std) with features
    between ``lo_px`` and ``hi_px`` pixels across."""
    fy, fx = np.fft.fftfreq(size).astype(np.float32), np.fft.rfftfreq(size).astype(np.float32)
    fr = np.hypot(fy[:, None], fx[None, :])
    lo, hi = 1.0 / max(hi_px, 1.0), 1.0 / max(lo_px, 1.0)
    band = np.where((fr >= lo) & (fr <= hi), 1.0 / np.maximum(fr, 1e-9), 0.0).astype(np.float32)
    white = rng.standard_normal((size, size), dtype=np.float32)
    field = scipy.fft.irfft2(band * scipy.fft.rfft2(white), s=(size, size)).astype(np.float32)
    std = float(field.std())
    return (field - field.mean()) / (std if std > 0 else 1.0)


def _wave(size: int, wavelength_px: float, heading_rad: float, warp: np.ndarray) -> np.ndarray:
    """A seamless sinusoid of roughly this wavelength/heading (the wave vector is rounded to
    whole cycles per tile so the tile stays periodic), its phase bent by ``warp``."""
    cycles = size / wavelength_px
    kx = round(cycles * math.sin(heading_rad))  # tile x = east
    ky = round(cycles * math.cos(heading_rad))  # tile y = north
    if kx == 0 and ky == 0:
        ky = 1
    y, x = np.mgrid[0:size, 0:size].astype(np.float32)
    return np.sin(2 * np.pi * (kx * x + ky * y) / size + warp)


@dataclass
class SandTexture:
    """Pyramid of BGR tiles: ``levels[i]`` covers the same TILE_PX * 1 mm with 2^i mm pixels."""

    levels: list[np.ndarray]
    patches: np.ndarray  # (PATCH_TILE_PX, PATCH_TILE_PX) uint8 brightness, 128 = 1.0
    _canvases: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)

    @classmethod
    def make(cls, sand: Sand, size: int = TILE_PX) -> SandTexture:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([sand.texture_seed, 17])))
        coarse = periodic_noise(rng, size, 60, 400)
        mid = periodic_noise(rng, size, 8, 40)
        grain = periodic_noise(rng, size, 1, 3)
        warp = 1.5 * periodic_noise(rng, size, 80, 500)
        ripple = _wave(
            size, sand.ripple_wavelength_m / TILE_M_PER_PX, sand.ripple_heading_rad, warp
        )
        # ripples: sharp crests, wide troughs; shaded as if lit from the lamp's side
        ripple = np.sign(ripple) * np.abs(ripple) ** 0.7
        shade = (
            1.0 + 0.04 * coarse + 0.05 * mid + 0.08 * grain + 0.22 * sand.ripple_strength * ripple
        )
        # a sprinkle of darker and lighter grains (shell grit, dark minerals)
        speck = rng.uniform(size=(size, size)).astype(np.float32)
        shade = shade - 0.25 * (speck > 0.996) + 0.18 * (speck < 0.003)
        bgr = np.array(sand.colour_rgb[::-1], np.float32)
        tint = 1.0 + 0.03 * periodic_noise(rng, size, 30, 200)[..., None] * np.array(
            [0.6, -0.2, -0.6], np.float32
        )
        img = np.clip(shade[..., None] * bgr * tint * 255.0, 0, 255).astype(np.uint8)
        levels = [img]
        while levels[-1].shape[0] > 64:
            levels.append(cv2.pyrDown(levels[-1]))
        patch = periodic_noise(rng, PATCH_TILE_PX, 6, 60)
        patches = np.clip(128 * (1.0 + 0.08 * patch), 0, 255).astype(np.uint8)
        return cls(levels, patches)

    @staticmethod
    @lru_cache(maxsize=4)
    def cached(sand: Sand) -> SandTexture:
        """One texture per sand look in this process (renderers of the same world share it)."""
        return SandTexture.make(sand)

    def level_for(self, gsd_m: float) -> tuple[int, float]:
        """The pyramid level (and its metres per pixel) for a view sampling ``gsd_m`` per pixel:
        the nearest in scale (at most sqrt(2) texels per pixel either way: sharp enough, and
        the warp reads little memory); the coarsest where the view misses the seabed."""
        top = len(self.levels) - 1
        if not math.isfinite(gsd_m):
            return top, TILE_M_PER_PX * 2**top
        if gsd_m <= TILE_M_PER_PX:
            return 0, TILE_M_PER_PX
        level = min(int(round(math.log2(gsd_m / TILE_M_PER_PX))), top)
        return level, TILE_M_PER_PX * 2**level

    def canvas(self, level: int, view_px: int) -> np.ndarray:
        """Level ``level`` repeated so that a view spanning up to ``view_px`` canvas pixels
        from anywhere in the first tile stays inside (cached)."""
        tile = self.levels[level]
        reps = int(math.ceil((tile.shape[0] + view_px) / tile.shape[0]))
        key = (level, reps)
        out = self._canvases.get(key)
        if out is None:
            out = np.ascontiguousarray(np.tile(tile, (reps, reps, 1)))
            self._canvases[key] = out
        return out
