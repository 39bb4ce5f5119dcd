"""Underwater image formation: the vehicle's lamps, daylight, attenuation and veiling light.

For a surface of colour J at range r along a ray (per colour channel c)::

    I = E * ( J * (ambient * T + lamp * beam * cos_i / r^2 * T^2) + veil * (1 - T) ),  T = exp(-c r)

The lamps sit beside the lens and point along the view (a wide beam: cos^2 of the angle off the
axis; closer than MIN_RANGE_M they light no brighter, being off to the side);
light reaching the seabed from them crosses the water twice (T^2), daylight once. E is a fixed
exposure that makes a surface at the camera's ``exposure_range_m`` well lit, so the image
darkens and greens as the vehicle climbs. The per-pixel terms are smooth: they are computed
on a coarse grid and enlarged (cheap), then applied with saturating uint8 arithmetic.

Like a real camera's auto exposure, ``LightMaps.maps`` then scales E so the seabed in view has a
typical brightness, within a factor AUTO_EXPOSURE_RANGE of the fixed exposure: the picture
keeps the lamps' fall-off across it but does not go black when the vehicle climbs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from sim.world import Water

GRID_PX = 8  # the light maps' grid step
GAIN_SCALE = 128.0  # gain maps are uint8 with 128 = x1 (so up to x2)
MIN_RANGE_M = 0.25
PART_LAMP_RANGE_M = 0.4  # parts nearer than this (the arm) are lit as if this far
BEAM_EXPONENT = 2.0
TARGET = 0.85
SEABED_ALBEDO = 0.55  # auto exposure aims a surface this bright at AUTO_EXPOSURE_LEVEL
AUTO_EXPOSURE_LEVEL = 0.47
AUTO_EXPOSURE_RANGE = 4.0


@dataclass(frozen=True)
class Lighting:
    water: Water
    exposure: float

    @classmethod
    def for_range(cls, water: Water, exposure_range_m: float) -> Lighting:
        """Exposure that maps a white surface facing the camera at this range to TARGET."""
        t = math.exp(-water.attenuation_rgb_per_m[1] * exposure_range_m)
        lit = water.ambient * t + water.lamp / max(exposure_range_m, MIN_RANGE_M) ** 2 * t * t
        veil = water.veil_rgb[1] * (1 - t)
        return cls(water, TARGET / max(lit + veil, 1e-3))

    def with_exposure(self, exposure: float) -> Lighting:
        return replace(self, exposure=exposure)

    def transmission(self, range_m: np.ndarray) -> np.ndarray:
        """T (..., 3) in BGR order for ranges (...)."""
        c = np.array(self.water.attenuation_rgb_per_m[::-1], np.float32)
        r = np.asarray(range_m, np.float32)[..., None]
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(r), np.exp(-c * np.minimum(r, 1e4)), 0.0).astype(np.float32)

    def surface(
        self, range_m: np.ndarray, off_axis_cos: np.ndarray, incidence_cos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gain, veil) (..., 3) BGR for surfaces at these ranges: I = gain * J + veil."""
        w = self.water
        t = self.transmission(range_m)
        r = np.maximum(np.nan_to_num(np.asarray(range_m, np.float32), posinf=1e4), MIN_RANGE_M)
        beam = np.clip(np.asarray(off_axis_cos, np.float32), 0, 1) ** BEAM_EXPONENT
        lamp = w.lamp * beam * np.clip(np.asarray(incidence_cos, np.float32), 0.1, 1) / (r * r)
        gain = self.exposure * (w.ambient * t + lamp[..., None] * t * t)
        veil = self.exposure * np.array(w.veil_rgb[::-1], np.float32) * (1 - t)
        return gain, veil

    def colour(
        self,
        rgb: tuple[float, float, float],
        range_m: float,
        off_axis_cos: float = 1.0,
        incidence_cos: float = 1.0,
    ) -> tuple[float, float, float]:
        """The BGR colour (0..255) of a surface of colour ``rgb`` (0..1) at this range (the
        scalar twin of ``surface``, for drawing parts)."""
        w = self.water
        r = max(range_m, PART_LAMP_RANGE_M)
        lamp = (
            w.lamp
            * min(max(off_axis_cos, 0.0), 1.0) ** BEAM_EXPONENT
            * min(max(incidence_cos, 0.1), 1.0)
            / (r * r)
        )
        out = []
        for c, j, v in zip(w.attenuation_rgb_per_m[::-1], rgb[::-1], w.veil_rgb[::-1], strict=True):
            t = math.exp(-c * range_m)
            out.append(
                min(
                    max(
                        self.exposure * (j * (w.ambient * t + lamp * t * t) + v * (1 - t)) * 255,
                        0.0,
                    ),
                    255.0,
                )
            )
        return out[0], out[1], out[2]


class LightMaps:
    """The seabed's gain and veil images for one camera (rays cached, maps per frame)."""

    def __init__(self, view_rays: np.ndarray, width: int, height: int) -> None:
        self.rays = view_rays  # (gh, gw, 3) unit optical rays on the grid
        self.size = (width, height)

    def maps(
        self,
        lighting: Lighting,
        ranges_m: np.ndarray,
        down: np.ndarray,
        patches: np.ndarray | None = None,
        auto_exposure: bool = True,
    ) -> tuple[np.ndarray, np.ndarray, Lighting]:
        """(gain8, veil8, lighting): uint8 (h, w, 3) images from the grid rays' ranges to the
        seabed and their NED down components (View.plane_ranges), and the lighting with this
        frame's exposure; ``patches`` (grid-sized, 128 = 1) scales the seabed's brightness."""
        gain, veil = lighting.surface(ranges_m, self.rays[..., 2], down)
        up = np.clip(-down, 0, 1)[..., None]  # looking up: brighter water
        veil = veil * (1.0 + 0.8 * up)
        if auto_exposure:
            level = float(np.mean(gain[..., 1]) * SEABED_ALBEDO + np.mean(veil[..., 1]))
            scale = float(
                np.clip(
                    AUTO_EXPOSURE_LEVEL / max(level, 1e-6),
                    1 / AUTO_EXPOSURE_RANGE,
                    AUTO_EXPOSURE_RANGE,
                )
            )
            gain, veil = gain * scale, veil * scale
            lighting = lighting.with_exposure(lighting.exposure * scale)
        if patches is not None:
            gain = gain * (patches.astype(np.float32)[..., None] / GAIN_SCALE)
        gain8 = np.clip(gain * GAIN_SCALE, 0, 255).astype(np.uint8)
        veil8 = np.clip(veil * 255, 0, 255).astype(np.uint8)
        return self._enlarge(gain8), self._enlarge(veil8), lighting

    def _enlarge(self, grid: np.ndarray) -> np.ndarray:
        # smooth terms: a plain resize is within a grid step of exact, invisible here
        return cv2.resize(grid, self.size, interpolation=cv2.INTER_LINEAR)
