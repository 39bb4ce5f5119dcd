"""Forward kinematics: chamber lengths (l1, l2, l3, le) -> tip position and backbone curve.

Eq. 1-3 give the arc parameters of bending segment 1 from its chamber lengths, Eq. 4-6 those of
segment 2 (same curvature and angle, direction turned by pi), Eq. 7-10 chain the homogeneous
transforms. The paper writes Eq. 8 for a segment growing along +z; our arm hangs towards -z, so
every transform here is the paper's conjugated by the mirror M = diag(1, 1, -1, 1) (x, y and the
azimuth phi are unchanged, z changes sign). Composing the two opposite segments gives R = I (the
gripper always points straight down) and the closed form used by :func:`forward`::

    x, y = 2 L (1 - cos t)/t * (cos phi, sin phi)      z = -(2 L sin(t)/t + l_e + tool_offset)

with t = theta and L = (l1 + l2 + l3)/3 the centre-line length of a segment (L = r theta). It is
written with sinc-type factors, so it is finite at theta = 0 (straight arm, r = inf). The
explicit matrices are available from :func:`frames` (tests check both agree).

Lengths are in m; arrays of shape (..., 4) give results of shape (..., 3).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .geometry import ArmGeometry, resolve

_SQRT3 = math.sqrt(3.0)
_TINY = 1e-300


def _sinc(t: np.ndarray) -> np.ndarray:
    """sin(t)/t for t >= 0, exact at 0 without a branch (sin t == t for tiny t)."""
    return (np.sin(t) + _TINY) / (t + _TINY)


def _sinc1(t: float) -> float:
    return (math.sin(t) + _TINY) / (t + _TINY)


def _as_lengths(lengths: Any) -> np.ndarray:
    arr = np.asarray(lengths, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ValueError(f"lengths must have shape (..., 4) (l1, l2, l3, le), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("lengths must be finite")
    if np.any(arr <= 0):
        raise ValueError("chamber lengths must be positive (m)")
    return arr


def arc_parameters(lengths: Any, geometry: ArmGeometry | None = None) -> tuple[np.ndarray, ...]:
    """Eq. 1-3: arc parameters of bending segment 1 from its chamber lengths.

    Returns ``(theta_rad, phi_rad, centre_length_m)``: bending angle, bending direction
    (``atan2``, in (-pi, pi]; 0 when the arm is straight) and centre-line length
    ``L = r theta``. The curvature is ``kappa = theta / L`` (Eq. 1) and the radius ``r = L/theta``
    (infinite when straight). The square root of Eq. 1/3 is evaluated in its equivalent
    cancellation-free form ``sqrt(((l1-l2)^2 + (l1-l3)^2 + (l2-l3)^2) / 2)``.
    Segment 2 has the same theta and L, and phi + pi (Eq. 4-6).
    """
    g = resolve(geometry)
    arr = _as_lengths(lengths)
    l1, l2, l3 = arr[..., 0], arr[..., 1], arr[..., 2]
    q = np.sqrt(0.5 * ((l1 - l2) ** 2 + (l1 - l3) ** 2 + (l2 - l3) ** 2))
    theta = 2.0 * q / (3.0 * g.chamber_offset_m)
    phi = np.arctan2(l2 + l3 - 2.0 * l1, _SQRT3 * (l2 - l3))
    centre = (l1 + l2 + l3) / 3.0
    return theta, phi, centre


def forward(lengths: Any, geometry: ArmGeometry | None = None) -> np.ndarray:
    """Tip position (m) from chamber lengths ``(l1, l2, l3, le)`` (m).

    ``lengths`` of shape (4,) gives shape (3,) (a fast scalar path), shape (..., 4) gives
    (..., 3). The tip is the end of the elongation segment plus ``geometry.tool_offset_m``
    straight below it. Limits are not checked here (see :func:`check_lengths`).
    """
    g = resolve(geometry)
    if (
        isinstance(lengths, (tuple, list))
        and len(lengths) == 4
        or (isinstance(lengths, np.ndarray) and lengths.shape == (4,))
    ):
        return _forward_one(*(float(v) for v in lengths), g)
    arr = _as_lengths(lengths)
    theta, phi, centre = arc_parameters(arr, g)
    t = 0.5 * theta
    sn, cs = np.sin(t), np.cos(t)
    s = _sinc(t)
    rho = 2.0 * centre * sn * s
    out = np.empty(arr.shape[:-1] + (3,))
    out[..., 0] = rho * np.cos(phi)
    out[..., 1] = rho * np.sin(phi)
    out[..., 2] = -(2.0 * centre * s * cs + arr[..., 3] + g.tool_offset_m)
    return out


def _forward_one(l1: float, l2: float, l3: float, le: float, g: ArmGeometry) -> np.ndarray:
    if not all(math.isfinite(v) and v > 0 for v in (l1, l2, l3, le)):
        raise ValueError(f"lengths must be finite and positive (m), got {(l1, l2, l3, le)}")
    q = math.sqrt(0.5 * ((l1 - l2) ** 2 + (l1 - l3) ** 2 + (l2 - l3) ** 2))
    t = q / (3.0 * g.chamber_offset_m)  # half the bending angle
    phi = math.atan2(l2 + l3 - 2.0 * l1, _SQRT3 * (l2 - l3))
    centre = (l1 + l2 + l3) / 3.0
    sn, cs = math.sin(t), math.cos(t)
    s = _sinc1(t)
    rho = 2.0 * centre * sn * s
    return np.array(
        [rho * math.cos(phi), rho * math.sin(phi), -(2.0 * centre * s * cs + le + g.tool_offset_m)]
    )


# --- explicit homogeneous transforms (Eq. 7-10) -------------------------------------------
def bending_transform(theta_rad: Any, phi_rad: Any, centre_length_m: Any) -> np.ndarray:
    """Eq. 8 in the hanging frame: ``Rz(phi) * B(theta) * Rz(-phi)``, shape (..., 4, 4).

    ``B`` bends a segment of centre-line length L = r theta from -z towards +x. The translation
    ``r (1 - cos theta), r sin theta`` of Eq. 8 is written ``L (1 - cos theta)/theta,
    L sin(theta)/theta`` so a straight segment (r = inf) is exact.
    """
    theta, phi, centre = np.broadcast_arrays(
        np.asarray(theta_rad, float), np.asarray(phi_rad, float), np.asarray(centre_length_m, float)
    )
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(phi), np.sin(phi)
    t = 0.5 * theta
    s = _sinc(t)
    horiz = centre * np.sin(t) * s  # L (1 - cos theta) / theta
    vert = centre * s * np.cos(t)  # L sin(theta) / theta
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0] = cp * cp * ct + sp * sp
    T[..., 0, 1] = cp * sp * (ct - 1.0)
    T[..., 0, 2] = -cp * st
    T[..., 1, 0] = cp * sp * (ct - 1.0)
    T[..., 1, 1] = sp * sp * ct + cp * cp
    T[..., 1, 2] = -sp * st
    T[..., 2, 0] = cp * st
    T[..., 2, 1] = sp * st
    T[..., 2, 2] = ct
    T[..., 0, 3] = horiz * cp
    T[..., 1, 3] = horiz * sp
    T[..., 2, 3] = -vert
    T[..., 3, 3] = 1.0
    return T


def elongation_transform(length_m: Any) -> np.ndarray:
    """Eq. 9 in the hanging frame: a translation by ``-length_m`` along z, shape (..., 4, 4)."""
    le = np.asarray(length_m, float)
    T = np.zeros(le.shape + (4, 4))
    T[..., 0, 0] = T[..., 1, 1] = T[..., 2, 2] = T[..., 3, 3] = 1.0
    T[..., 2, 3] = -le
    return T


def frames(lengths: Any, geometry: ArmGeometry | None = None) -> np.ndarray:
    """Frames of the arm, shape (..., 5, 4, 4), by Eq. 10: mount, end of bending segment 1, end
    of segment 2 (Eq. 4-6: same theta, phi + pi), end of the elongation segment, tip (tool)."""
    g = resolve(geometry)
    arr = _as_lengths(lengths)
    theta, phi, centre = arc_parameters(arr, g)
    t01 = bending_transform(theta, phi, centre)
    t12 = bending_transform(theta, phi + math.pi, centre)
    t23 = elongation_transform(arr[..., 3])
    t3t = elongation_transform(np.full(arr.shape[:-1], g.tool_offset_m))
    out = np.empty(arr.shape[:-1] + (5, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    out[..., 1, :, :] = t01
    out[..., 2, :, :] = t01 @ t12
    out[..., 3, :, :] = out[..., 2, :, :] @ t23
    out[..., 4, :, :] = out[..., 3, :, :] @ t3t
    return out


def joints(lengths: Any, geometry: ArmGeometry | None = None) -> np.ndarray:
    """Joint points (..., 5, 3): mount, segment 1 end, segment 2 end, elongation end, gripper
    end (``gripper_length_m`` below the elongation end) - the black dots of the paper's Fig. 8."""
    g = resolve(geometry)
    f = frames(lengths, g)
    pts = f[..., :4, :3, 3].copy()
    grip = f[..., 3, :3, 3] - f[..., 3, :3, 2] * g.gripper_length_m
    return np.concatenate([pts, grip[..., None, :]], axis=-2)


def backbone(
    lengths: Any, geometry: ArmGeometry | None = None, points_per_segment: int = 16
) -> np.ndarray:
    """Backbone curve as points, shape (..., 2 n + 3, 3) with ``n = points_per_segment``.

    Layout: the mount, n points along bending segment 1 (ending at its tip), n along segment 2,
    the end of the elongation segment, the end of the gripper. For drawing (3-D views, plots).
    """
    if points_per_segment < 1:
        raise ValueError("points_per_segment must be >= 1")
    g = resolve(geometry)
    arr = _as_lengths(lengths)
    theta, phi, centre = arc_parameters(arr, g)
    u = np.linspace(0.0, 1.0, points_per_segment + 1)[1:]
    th = theta[..., None] * u
    ln = centre[..., None] * u
    ph = np.broadcast_to(phi[..., None], th.shape)
    seg1 = bending_transform(th, ph, ln)  # (..., n, 4, 4)
    seg2_local = bending_transform(th, ph + math.pi, ln)
    f = frames(arr, g)
    end1 = f[..., 1, :, :][..., None, :, :]
    seg2 = end1 @ seg2_local
    end3 = f[..., 3, :3, 3]
    grip = end3 - f[..., 3, :3, 2] * g.gripper_length_m
    parts = [
        np.zeros(arr.shape[:-1] + (1, 3)),
        seg1[..., :3, 3],
        seg2[..., :3, 3],
        end3[..., None, :],
        grip[..., None, :],
    ]
    return np.concatenate(parts, axis=-2)


def check_lengths(lengths: Any, geometry: ArmGeometry | None = None) -> list[str]:
    """Limits that chamber lengths violate (empty when within limits), as readable strings."""
    g = resolve(geometry)
    arr = _as_lengths(lengths).reshape(-1, 4)
    theta, _phi, _c = arc_parameters(arr, g)
    problems: list[str] = []
    tol = 1e-10
    if np.any(theta > g.max_bending_rad + tol):
        problems.append(
            f"bending angle {math.degrees(float(theta.max())):.2f} deg > max "
            f"{math.degrees(g.max_bending_rad):.1f} deg"
        )
    bend = arr[:, :3]
    if np.any(bend < g.bending_length_m - tol):
        problems.append(
            f"bending chamber {float(bend.min()) * 1e3:.3f} mm shorter than its initial length "
            f"{g.bending_length_m * 1e3:.1f} mm"
        )
    strain = (bend.max(axis=1) - g.bending_length_m) / g.bending_length_m
    if np.any(strain > g.max_chamber_strain + tol):
        problems.append(
            f"chamber strain {float(strain.max()):.3f} > max {g.max_chamber_strain:.3f}"
        )
    le = arr[:, 3]
    if np.any(le < g.elongation_min_m - tol) or np.any(le > g.elongation_max_m + tol):
        problems.append(
            f"elongation {float(le.min()) * 1e3:.2f}..{float(le.max()) * 1e3:.2f} mm outside "
            f"{g.elongation_min_m * 1e3:.1f}..{g.elongation_max_m * 1e3:.1f} mm"
        )
    return problems
