"""The water current over the patch: a mean flow with a bottom boundary layer, slow swings of
direction and travelling gusts (pure, vectorised, deterministic for a seed)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

REFERENCE_HEIGHT_M = 1.0  # the mean speed is given 1 m above the seabed
MIN_HEIGHT_M = 0.02
MAX_PROFILE = 1.6  # the 1/7 power law is capped well above the seabed


@dataclass(frozen=True)
class CurrentField:
    mean_mps: float
    heading_rad: float  # direction the water flows towards, from north
    gust_fraction: float = 0.25  # speed swings by +- this fraction
    gust_period_s: float = 12.0
    gust_wavelength_m: float = 20.0
    swing_rad: float = 0.25  # the direction swings by +- this
    swing_period_s: float = 90.0
    phase_rad: float = 0.0  # seeded phases, so worlds differ
    swing_phase_rad: float = 0.0

    def velocity_ned_mps(self, north_m, east_m, depth_m, t_s: float, seabed_depth_m) -> np.ndarray:
        """Water velocity (..., 3) in NED (m/s) at these points and time; zero below the seabed."""
        n = np.asarray(north_m, float)
        e = np.asarray(east_m, float)
        d = np.asarray(depth_m, float)
        height = np.asarray(seabed_depth_m, float) - d
        profile = np.clip(np.maximum(height, MIN_HEIGHT_M) / REFERENCE_HEIGHT_M, 0.0, None) ** (
            1 / 7
        )
        profile = np.where(height > 0, np.minimum(profile, MAX_PROFILE), 0.0)
        heading = self.heading_rad + self.swing_rad * math.sin(
            2 * math.pi * t_s / self.swing_period_s + self.swing_phase_rad
        )
        along = n * math.cos(self.heading_rad) + e * math.sin(self.heading_rad)
        gust = 1.0 + self.gust_fraction * np.sin(
            2 * math.pi * (t_s / self.gust_period_s - along / self.gust_wavelength_m)
            + self.phase_rad
        )
        speed = self.mean_mps * profile * gust
        out = np.zeros(np.broadcast(n, e, d, height).shape + (3,))
        out[..., 0] = speed * math.cos(heading)
        out[..., 1] = speed * math.sin(heading)
        return out
