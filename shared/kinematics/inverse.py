"""Inverse kinematics (Eq. 11-14): tip position -> chamber lengths (l1, l2, l3, le).

For a target (x, y, z) (m, frame of :mod:`.geometry`):

1. Eq. 11, read as ``phi = atan2(y, x)``; we only need ``cos(phi - beta_j)``, which is the
   projection of the unit vector (x, y)/rho on chamber j (no trigonometry, no atan2 in the batch
   path), with rho = hypot(x, y).
2. Eq. 12: the chamber at its initial length is the one whose sector holds phi, i.e. the one
   nearest phi: the largest projection, ``c = max_j cos(phi - beta_j)`` in [0.5, 1].
3. Eq. 12 with Eq. 13 (written with rho instead of x / cos(phi), so it holds for every phi):
   ``l_init = theta (r - d c)`` and ``rho / 2 = r (1 - cos theta)``. Eliminating
   ``r = l_init / theta + d c`` leaves one scalar equation,
   ``f(theta) = l_init (1 - cos theta) / theta + d c (1 - cos theta) = rho / 2``, increasing on
   the physical branch [0, max_bending] (checked when an ArmGeometry is made). It is solved by
   Newton's method inside a shrinking bracket (a bisection step whenever Newton would leave it),
   from a quadratic first guess, all in half-angle/sinc form so theta = 0 is a regular point.
4. Eq. 14: ``l_j = theta (r - d cos(phi - beta_j)) = l_init + d theta (c - c_j)`` and
   ``l_e = -2 r sin(theta) - z = -z - 2 L sin(theta)/theta`` with ``L = r theta``.

On the arm's axis (x = y = 0) phi is undefined and r is infinite, but theta = 0 and every form
above is finite and continuous: all bending chambers are at ``l_init`` and ``l_e = -z - 2 l_init``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import (
    LIMIT_BENDING,
    LIMIT_ELONGATION,
    LIMIT_STRAIN,
    LIMIT_TOLERANCE,
    ArmGeometry,
    resolve,
)

# Chamber unit vectors (cos beta_j, sin beta_j) for beta = 90, 210, 330 deg, exact.
_H = math.sqrt(3.0) / 2.0
_CB = (0.0, -_H, _H)
_SB = (1.0, -0.5, -0.5)

# bit flags of the limits a point violates
_BEND, _STRAIN, _LE_LOW, _LE_HIGH = 1, 2, 4, 8


class UnreachableError(ValueError):
    """A target outside the workspace.

    Attributes:
        point: the target (m), shape (3,).
        limit: the (first) violated limit: ``"bending angle"``, ``"chamber strain"`` or
            ``"elongation range"``.
        limits: every violated limit, in that order.
        nearest: the nearest reachable point (m), shape (3,), searched in the target's vertical
            half-plane (same azimuth; the workspace is nearly axisymmetric).
        distance_m: distance from the target to ``nearest``.
        index: position of the point in a batch or trajectory (None for a single target).
        detail: the measured value against the limit, as text.
    """

    def __init__(
        self,
        point: Any,
        limits: tuple[str, ...],
        nearest: Any,
        detail: str,
        index: int | None = None,
        context: str = "",
    ) -> None:
        self.point = np.asarray(point, float).copy()
        self.limits = tuple(limits)
        self.limit = self.limits[0]
        self.nearest = np.asarray(nearest, float).copy()
        self.distance_m = float(np.linalg.norm(self.point - self.nearest))
        self.detail = detail
        self.index = index
        where = f"{context} " if context else ("" if index is None else f"point {index} ")
        mm = ", ".join(f"{v * 1e3:.2f}" for v in self.point)
        near = ", ".join(f"{v * 1e3:.2f}" for v in self.nearest)
        super().__init__(
            f"{where}target ({mm}) mm is unreachable: {self.limit} limit ({detail}); "
            f"nearest reachable point ({near}) mm, {self.distance_m * 1e3:.2f} mm away"
        )


# --- the root of Eq. 12 + 13 ----------------------------------------------------------------
# f(theta) = l0 (1 - cos theta)/theta + d c (1 - cos theta) = l0 sn s + 2 d c sn^2 with t = theta/2,
# sn = sin t, s = sin(t)/t; f'(theta) = l0 s (cos t - s/2) + 2 d c sn cos t. s is evaluated as
# (sn + tiny)/(t + tiny), which is exact for every t >= 0 (sin t == t in floating point for
# t < 1e-8) and needs no branch, so theta = 0 (the axis) is a regular point.
_TINY = 1e-300
_N_C, _N_Q = 17, 257  # first-guess table: c in [0.5, 1] x q = f / f(max_bending) in [0, 1]
_NEWTON_DONE = 1e-8  # rad: after a step this small the error is ~1e-15 (quadratic convergence)


@functools.lru_cache(maxsize=16)
def _guess_table(g: ArmGeometry) -> tuple[np.ndarray, list[float]]:
    """theta on a (c, q) grid, q = f(theta)/f(max_bending): the first guess of the solver."""
    theta = np.linspace(0.0, g.max_bending_rad, 8193)
    t = 0.5 * theta
    sn = np.sin(t)
    s = (sn + _TINY) / (t + _TINY)
    q = np.linspace(0.0, 1.0, _N_Q)
    rows = []
    for c in np.linspace(0.5, 1.0, _N_C):
        f = (g.bending_length_m * s + 2.0 * g.chamber_offset_m * c * sn) * sn
        rows.append(np.interp(q, f / f[-1], theta))
    table = np.array(rows)
    return table.reshape(-1), table.reshape(-1).tolist()


def _theta_batch(half_rho: np.ndarray, c: np.ndarray, g: ArmGeometry) -> np.ndarray:
    """theta in [0, max_bending] with f(theta) = half_rho, for half_rho <= f(max_bending).

    A bilinear look-up in a (c, q) table gives a first guess within ~1e-5 rad; Newton's method
    (f' > 0 on the branch) then converges in two or three steps. Any point not converged after
    a few steps is finished by a bracketed Newton/bisection solver, which cannot fail.
    """
    flat, _ = _guess_table(g)
    l0 = g.bending_length_m
    tmax = g.max_bending_rad
    dc = g.chamber_offset_m * c
    fmax = _f_max(c, g)
    ci = np.clip((c - 0.5) * (2.0 * (_N_C - 1)), 0.0, _N_C - 1.000001)
    qi = np.clip(half_rho / fmax * (_N_Q - 1), 0.0, _N_Q - 1.000001)
    i = ci.astype(np.intp)
    j = qi.astype(np.intp)
    a = ci - i
    b = qi - j
    k = i * _N_Q + j
    t00 = flat[k]
    t01 = flat[k + 1]
    t10 = flat[k + _N_Q]
    t11 = flat[k + _N_Q + 1]
    theta = (1.0 - a) * (t00 + b * (t01 - t00)) + a * (t10 + b * (t11 - t10))
    for _ in range(4):
        t = 0.5 * theta
        sn = np.sin(t)
        cs = np.cos(t)
        s = (sn + _TINY) / (t + _TINY)
        step = ((l0 * s + 2.0 * dc * sn) * sn - half_rho) / (
            l0 * s * (cs - 0.5 * s) + 2.0 * dc * sn * cs
        )
        theta -= step
        np.clip(theta, 0.0, tmax, out=theta)
        worst = np.abs(step)
        if theta.size == 0 or worst.max() <= _NEWTON_DONE:
            return theta
    slow = worst > _NEWTON_DONE
    theta[slow] = [_theta_bracketed(h, d, g) for h, d in zip(half_rho[slow], dc[slow], strict=True)]
    return theta


def _theta_one(half_rho: float, c: float, g: ArmGeometry) -> float:
    """Scalar twin of :func:`_theta_batch` (same table, same steps)."""
    _, table = _guess_table(g)
    l0 = g.bending_length_m
    tmax = g.max_bending_rad
    dc = g.chamber_offset_m * c
    ci = min(max((c - 0.5) * (2.0 * (_N_C - 1)), 0.0), _N_C - 1.000001)
    qi = min(max(half_rho / _f_max(c, g) * (_N_Q - 1), 0.0), _N_Q - 1.000001)
    i, j = int(ci), int(qi)
    a, b = ci - i, qi - j
    k = i * _N_Q + j
    t00, t01, t10, t11 = table[k], table[k + 1], table[k + _N_Q], table[k + _N_Q + 1]
    theta = (1.0 - a) * (t00 + b * (t01 - t00)) + a * (t10 + b * (t11 - t10))
    sin, cos = math.sin, math.cos
    for _ in range(4):
        t = 0.5 * theta
        sn = sin(t)
        cs = cos(t)
        s = (sn + _TINY) / (t + _TINY)
        step = ((l0 * s + 2.0 * dc * sn) * sn - half_rho) / (
            l0 * s * (cs - 0.5 * s) + 2.0 * dc * sn * cs
        )
        theta = min(max(theta - step, 0.0), tmax)
        if abs(step) <= _NEWTON_DONE:
            return theta
    return _theta_bracketed(half_rho, dc, g)


def _theta_bracketed(half_rho: float, dc: float, g: ArmGeometry) -> float:
    """Safeguarded root of f(theta) = half_rho on [0, max_bending]: Newton inside a shrinking
    bracket, a bisection step whenever Newton would leave it. Always converges."""
    l0 = g.bending_length_m
    lo, hi = 0.0, g.max_bending_rad
    theta = 0.5 * (lo + hi)
    for _ in range(200):
        t = 0.5 * theta
        sn, cs = math.sin(t), math.cos(t)
        s = (sn + _TINY) / (t + _TINY)
        f = (l0 * s + 2.0 * dc * sn) * sn - half_rho
        if f > 0.0:
            hi = theta
        else:
            lo = theta
        fp = l0 * s * (cs - 0.5 * s) + 2.0 * dc * sn * cs
        new = theta - f / fp if fp > 0 else 0.5 * (lo + hi)
        if not lo <= new <= hi:
            new = 0.5 * (lo + hi)
        if abs(new - theta) <= 1e-16 or hi - lo <= 1e-16:
            return new
        theta = new
    return theta


def _f_max(c: Any, g: ArmGeometry) -> Any:
    """f(max_bending) = the largest rho/2 reachable in a direction with projection c."""
    tm = g.max_bending_rad
    b = 1.0 - math.cos(tm)
    return g.bending_length_m * b / tm + g.chamber_offset_m * c * b


# --- batch and scalar solvers ---------------------------------------------------------------
def _solve_batch(pts: np.ndarray, g: ArmGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lengths (N, 4), theta (N,), flags (N,)) for points (N, 3)."""
    x = pts[:, 0]
    y = pts[:, 1]
    rho = np.hypot(x, y)
    safe = rho + (rho == 0.0)  # x = y = 0 -> unit vector (0, 0), c = 0, theta = 0
    ux = x / safe
    uy = y / safe
    p1 = uy
    p2 = _CB[1] * ux - 0.5 * uy
    p3 = _CB[2] * ux - 0.5 * uy
    c = np.maximum(np.maximum(p1, p2), p3)
    cmin = np.minimum(np.minimum(p1, p2), p3)
    half = 0.5 * rho
    fmax = _f_max(c, g)
    bend_bad = half > fmax * (1.0 + 1e-12) + LIMIT_TOLERANCE
    half = np.minimum(half, fmax)
    d = g.chamber_offset_m
    theta = _theta_batch(half, c, g)
    dth = d * theta
    l0 = g.bending_length_m
    out = np.empty((pts.shape[0], 4))
    out[:, 0] = l0 + dth * (c - p1)
    out[:, 1] = l0 + dth * (c - p2)
    out[:, 2] = l0 + dth * (c - p3)
    t = 0.5 * theta
    s = (np.sin(t) + _TINY) / (t + _TINY)
    centre = l0 + dth * c
    out[:, 3] = -(pts[:, 2] + g.tool_offset_m) - 2.0 * centre * s * np.cos(t)
    flags = np.where(bend_bad, _BEND, 0)
    strain = dth * (c - cmin) / l0
    flags |= np.where(strain > g.max_chamber_strain + LIMIT_TOLERANCE, _STRAIN, 0)
    le = out[:, 3]
    flags |= np.where(le < g.elongation_min_m - LIMIT_TOLERANCE, _LE_LOW, 0)
    flags |= np.where(le > g.elongation_max_m + LIMIT_TOLERANCE, _LE_HIGH, 0)
    return out, theta, flags


def _solve_one(
    x: float, y: float, z: float, g: ArmGeometry
) -> tuple[list[float], float, float, int]:
    """(lengths, theta, c, flags) for one point."""
    rho = math.hypot(x, y)
    ux, uy = (x / rho, y / rho) if rho > 0.0 else (0.0, 0.0)
    p1 = uy
    p2 = _CB[1] * ux - 0.5 * uy
    p3 = _CB[2] * ux - 0.5 * uy
    c = max(p1, p2, p3)
    cmin = min(p1, p2, p3)
    half = 0.5 * rho
    fmax = _f_max(c, g)
    flags = 0
    if half > fmax * (1.0 + 1e-12) + LIMIT_TOLERANCE:
        flags |= _BEND
        half = fmax
    d = g.chamber_offset_m
    l0 = g.bending_length_m
    theta = _theta_one(half, c, g)
    dth = d * theta
    t = 0.5 * theta
    s = (math.sin(t) + _TINY) / (t + _TINY)
    le = -(z + g.tool_offset_m) - 2.0 * (l0 + dth * c) * s * math.cos(t)
    lengths = [l0 + dth * (c - p1), l0 + dth * (c - p2), l0 + dth * (c - p3), le]
    if dth * (c - cmin) / l0 > g.max_chamber_strain + LIMIT_TOLERANCE:
        flags |= _STRAIN
    if le < g.elongation_min_m - LIMIT_TOLERANCE:
        flags |= _LE_LOW
    elif le > g.elongation_max_m + LIMIT_TOLERANCE:
        flags |= _LE_HIGH
    return lengths, theta, c, flags


def _is_single(points: Any) -> bool:
    if isinstance(points, np.ndarray):
        return points.shape == (3,)
    return (
        isinstance(points, (tuple, list)) and len(points) == 3 and not hasattr(points[0], "__len__")
    )


def inverse(points: Any, geometry: ArmGeometry | None = None, *, return_mask: bool = False) -> Any:
    """Chamber lengths ``(l1, l2, l3, le)`` (m) that put the tip at ``points`` (m).

    Args:
        points: one target, shape (3,) (a fast scalar path, a few microseconds), or targets of
            shape (..., 3) (vectorised, no Python loop per point).
        geometry: the arm; default :data:`~shared.kinematics.geometry.DEFAULT_GEOMETRY`.
        return_mask: if False (default) an unreachable target raises :class:`UnreachableError`
            (for a batch: the first one, with its ``index`` in the flattened batch). If True,
            return ``(lengths, valid)`` instead: ``valid`` has the batch shape and unreachable
            rows of ``lengths`` are NaN.

    Returns:
        lengths of shape (4,) or (..., 4); with ``return_mask`` also the boolean mask.
    """
    g = resolve(geometry)
    if _is_single(points):
        x, y, z = (float(v) for v in points)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise ValueError(f"target must be finite, got {(x, y, z)}")
        lengths, theta, _c, flags = _solve_one(x, y, z, g)
        if flags:
            if return_mask:
                return np.full(4, np.nan), np.bool_(False)
            raise _error((x, y, z), flags, lengths, theta, g)
        out = np.array(lengths)
        return (out, np.bool_(True)) if return_mask else out
    arr = np.asarray(points, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"points must have shape (3,) or (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("targets must be finite")
    flat = arr.reshape(-1, 3)
    lengths, theta, flags = _solve_batch(flat, g)
    bad = flags != 0
    if return_mask:
        lengths[bad] = np.nan
        return lengths.reshape(arr.shape[:-1] + (4,)), ~bad.reshape(arr.shape[:-1])
    if bad.any():
        i = int(np.argmax(bad))
        raise _error(flat[i], int(flags[i]), lengths[i], float(theta[i]), g, index=i)
    return lengths.reshape(arr.shape[:-1] + (4,))


def reachable(points: Any, geometry: ArmGeometry | None = None) -> np.ndarray:
    """Boolean mask of the targets (..., 3) that lie inside the workspace."""
    return inverse(points, geometry, return_mask=True)[1]


def violations(point: Any, geometry: ArmGeometry | None = None) -> tuple[str, ...]:
    """The limits a single target violates (empty tuple when reachable)."""
    g = resolve(geometry)
    x, y, z = (float(v) for v in point)
    _l, _t, _c, flags = _solve_one(x, y, z, g)
    return _names(flags)


def _names(flags: int) -> tuple[str, ...]:
    names = []
    if flags & _BEND:
        names.append(LIMIT_BENDING)
    if flags & _STRAIN:
        names.append(LIMIT_STRAIN)
    if flags & (_LE_LOW | _LE_HIGH):
        names.append(LIMIT_ELONGATION)
    return tuple(names)


def _error(point, flags, lengths, theta, g, index=None, context="") -> UnreachableError:
    names = _names(flags)
    if flags & _BEND:
        detail = (
            f"needs a bending angle above the max {math.degrees(g.max_bending_rad):.1f} deg; "
            f"horizontal reach {math.hypot(point[0], point[1]) * 1e3:.1f} mm is too far out"
        )
    elif flags & _STRAIN:
        strain = (max(lengths[:3]) - g.bending_length_m) / g.bending_length_m
        detail = f"chamber strain {strain:.3f} > max {g.max_chamber_strain:.3f}"
    elif flags & _LE_LOW:
        detail = (
            f"l_e = {lengths[3] * 1e3:.2f} mm < min {g.elongation_min_m * 1e3:.1f} mm: the target "
            "is too close to the mount"
        )
    else:
        detail = (
            f"l_e = {lengths[3] * 1e3:.2f} mm > max {g.elongation_max_m * 1e3:.1f} mm: the target "
            "is too far below the mount"
        )
    return UnreachableError(point, names, nearest_reachable(point, g), detail, index, context)


# --- nearest reachable point ------------------------------------------------------------------
def _arc_point(theta, c, le, g: ArmGeometry):
    """(rho, z) of the tip for bending angle theta, projection c and elongation le."""
    t = 0.5 * np.asarray(theta, float)
    s = (np.sin(t) + _TINY) / (t + _TINY)
    centre = g.bending_length_m + g.chamber_offset_m * c * 2.0 * t
    rho = 2.0 * centre * np.sin(t) * s
    z = -(2.0 * centre * s * np.cos(t) + le + g.tool_offset_m)
    return rho, z


def nearest_reachable(
    point: Any, geometry: ArmGeometry | None = None, samples: int = 4097
) -> np.ndarray:
    """Nearest reachable point (m) to ``point``, in the point's own vertical half-plane.

    At a fixed azimuth the workspace is the band between the curves traced by the tip for
    theta in [0, theta_lim] with ``l_e`` at its two limits, closed by the segment at theta_lim;
    the nearest boundary point is found on a fine polyline and moved back onto the exact curve,
    so the returned point is reachable (to the limit tolerance). Returns ``point`` itself when it
    is reachable.
    """
    g = resolve(geometry)
    p = np.asarray(point, float).reshape(3)
    x, y, z = (float(v) for v in p)
    _l, _t, _c, flags = _solve_one(x, y, z, g)
    if not flags:
        return p.copy()
    rho_t = math.hypot(x, y)
    phi = math.atan2(y, x)
    cp, sp = math.cos(phi), math.sin(phi)
    proj = [cp * _CB[j] + sp * _SB[j] for j in range(3)]
    c = max(proj)
    theta_lim = float(g.bend_limit_rad(phi))
    theta = np.linspace(0.0, theta_lim, samples)
    lo, hi = g.elongation_min_m, g.elongation_max_m
    r_top, z_top = _arc_point(theta, c, lo, g)
    _r, z_bot = _arc_point(theta, c, hi, g)
    best = (math.inf, 0.0, lo)  # (distance^2, theta, l_e)
    for zs, le in ((z_top, lo), (z_bot, hi)):
        ax, az = r_top[:-1], zs[:-1]
        bx, bz = r_top[1:] - ax, zs[1:] - az
        denom = bx * bx + bz * bz
        u = np.clip(((rho_t - ax) * bx + (z - az) * bz) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
        d2 = (ax + u * bx - rho_t) ** 2 + (az + u * bz - z) ** 2
        i = int(np.argmin(d2))
        if d2[i] < best[0]:
            best = (float(d2[i]), float(theta[i] + u[i] * (theta[i + 1] - theta[i])), le)
    # the outer edge, theta = theta_lim, l_e in [lo, hi]: a vertical segment
    r_lim, z_lim_top = _arc_point(theta_lim, c, lo, g)
    drop = -float(z_lim_top) - g.tool_offset_m - lo  # vertical reach of the bent segments
    le_edge = min(max(-(z + g.tool_offset_m) - drop, lo), hi)
    _r2, z_edge = _arc_point(theta_lim, c, le_edge, g)
    d2 = (float(r_lim) - rho_t) ** 2 + (float(z_edge) - z) ** 2
    if d2 < best[0]:
        best = (d2, theta_lim, le_edge)
    _d2, th, le = best
    r, zz = _arc_point(min(th, theta_lim), c, le, g)
    return np.array([float(r) * cp, float(r) * sp, float(zz)])


@dataclass(frozen=True, slots=True)
class ArcSolution:
    """Full inverse solution of one target: arc parameters and chamber lengths (SI units)."""

    point_m: tuple[float, float, float]
    theta_rad: float
    phi_rad: float  # atan2(y, x) in [0, 2 pi); undefined (reported 0) on the axis
    radius_m: float  # r = 1/kappa of each bending segment; inf when straight
    centre_length_m: float  # L = r theta of each bending segment
    initial_chamber: int  # 1, 2 or 3: the chamber left at its initial length (Eq. 12)
    lengths_m: tuple[float, float, float, float]


def solve(point: Any, geometry: ArmGeometry | None = None) -> ArcSolution:
    """:func:`inverse` for one target, with its arc parameters (theta, phi, r, L)."""
    g = resolve(geometry)
    x, y, z = (float(v) for v in point)
    lengths = inverse((x, y, z), g)
    _l, theta, c, _f = _solve_one(x, y, z, g)
    phi = math.atan2(y, x) % (2 * math.pi) if (x or y) else 0.0
    centre = g.bending_length_m + g.chamber_offset_m * theta * c
    radius = centre / theta if theta > 0 else math.inf
    k = int(np.argmin(lengths[:3])) + 1
    return ArcSolution((x, y, z), theta, phi, radius, centre, k, tuple(float(v) for v in lengths))
