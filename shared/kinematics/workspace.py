"""Workspace of the arm: sampling the reachable set and measuring it (the paper's Fig. 7).

The reachable set is sampled in the arm's own coordinates - bending direction phi, bending angle
theta in [0, theta_lim(phi)] and elongation l_e in its range - turned into chamber lengths by
Eq. 14 and into tip positions by :func:`~shared.kinematics.forward`. At a fixed azimuth it is a
band between two curves l_e apart, so the whole set is a bowl-shaped shell: the paper calls it a
"plate about 400 mm across and 100 mm tall".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .forward import forward
from .geometry import CHAMBER_ANGLES_RAD, ArmGeometry, resolve

#: The paper's Fig. 7 workspace: about 400 mm in diameter and 100 mm tall.
PAPER_FIG7_DIAMETER_M = 0.400
PAPER_FIG7_HEIGHT_M = 0.100


def arm_lengths(
    theta_rad: Any, phi_rad: Any, elongation_m: Any, geometry: ArmGeometry | None = None
) -> np.ndarray:
    """Eq. 14 from arc parameters: chamber lengths (..., 4) for bending angle, direction and
    elongation (broadcast together), with the chamber nearest ``phi`` at its initial length."""
    g = resolve(geometry)
    theta, phi, le = np.broadcast_arrays(
        np.asarray(theta_rad, float), np.asarray(phi_rad, float), np.asarray(elongation_m, float)
    )
    c = np.stack([np.cos(phi - b) for b in CHAMBER_ANGLES_RAD], axis=-1)
    ck = c.max(axis=-1, keepdims=True)
    out = np.empty(theta.shape + (4,))
    out[..., :3] = g.bending_length_m + g.chamber_offset_m * theta[..., None] * (ck - c)
    out[..., 3] = le
    return out


def sample_workspace(
    geometry: ArmGeometry | None = None, n_phi: int = 120, n_theta: int = 30, n_elongation: int = 7
) -> np.ndarray:
    """Tip positions (M, 3) on a regular grid of (phi, theta / theta_lim, l_e) over the reachable
    set, boundary included (theta = theta_lim, both ends of the elongation range)."""
    g = resolve(geometry)
    phi = np.linspace(0.0, 2 * math.pi, n_phi, endpoint=False)
    frac = np.linspace(0.0, 1.0, n_theta)
    le = np.linspace(g.elongation_min_m, g.elongation_max_m, n_elongation)
    theta = g.bend_limit_rad(phi)[:, None, None] * frac[None, :, None]
    lengths = arm_lengths(theta, phi[:, None, None], le[None, None, :], g)
    return forward(lengths.reshape(-1, 4), g)


@dataclass(frozen=True, slots=True)
class WorkspaceSize:
    """Size of the workspace (m).

    ``diameter_m`` is the widest extent through the axis, max over phi of
    ``rho_max(phi) + rho_max(phi + pi)``; ``min_diameter_m`` the narrowest (the reach depends a
    little on the direction relative to the chambers). ``height_m`` is the whole z extent, from
    the rim at minimum elongation down to the lowest point; ``thickness_m`` the vertical
    thickness of the shell at any radius (the elongation stroke).
    """

    diameter_m: float
    min_diameter_m: float
    radius_max_m: float
    z_top_m: float
    z_bottom_m: float
    height_m: float
    thickness_m: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def workspace_size(
    geometry: ArmGeometry | None = None, n_phi: int = 720, n_theta: int = 400
) -> WorkspaceSize:
    """Measure the workspace from a dense sample of its boundary curves."""
    g = resolve(geometry)
    phi = np.linspace(0.0, 2 * math.pi, n_phi, endpoint=False)
    lim = g.bend_limit_rad(phi)
    rim = forward(arm_lengths(lim, phi, g.elongation_min_m, g), g)
    rho = np.hypot(rim[:, 0], rim[:, 1])
    half = n_phi // 2 if n_phi % 2 == 0 else None
    if half is None:
        raise ValueError("n_phi must be even")
    across = rho + np.roll(rho, -half)
    theta = lim[:, None] * np.linspace(0.0, 1.0, n_theta)[None, :]
    top = forward(arm_lengths(theta, phi[:, None], g.elongation_min_m, g), g)[..., 2]
    bottom = forward(arm_lengths(theta, phi[:, None], g.elongation_max_m, g), g)[..., 2]
    z_top, z_bottom = float(top.max()), float(bottom.min())
    return WorkspaceSize(
        diameter_m=float(across.max()),
        min_diameter_m=float(across.min()),
        radius_max_m=float(rho.max()),
        z_top_m=z_top,
        z_bottom_m=z_bottom,
        height_m=z_top - z_bottom,
        thickness_m=g.elongation_max_m - g.elongation_min_m,
    )


def path_margins(points_m: Any, geometry: ArmGeometry | None = None) -> dict[str, float]:
    """How far inside its limits the arm stays along a path of targets (N, 3): smallest margin
    to each limit (m for elongation, rad for bending, 1 for strain; negative: outside)."""
    from .inverse import _solve_batch

    g = resolve(geometry)
    pts = np.asarray(points_m, float).reshape(-1, 3)
    lengths, theta, flags = _solve_batch(pts, g)
    phi = np.arctan2(pts[:, 1], pts[:, 0])
    strain = (lengths[:, :3].max(axis=1) - g.bending_length_m) / g.bending_length_m
    return {
        "reachable": bool(np.all(flags == 0)),
        "elongation_min_margin_m": float(np.min(lengths[:, 3] - g.elongation_min_m)),
        "elongation_max_margin_m": float(np.min(g.elongation_max_m - lengths[:, 3])),
        "bending_margin_rad": float(np.min(g.bend_limit_rad(phi) - theta)),
        "strain_margin": float(np.min(g.max_chamber_strain - strain)),
        "max_bending_rad": float(np.max(theta)),
    }
