"""Depth compensation (the paper's Eq. 15) and the pressure limits checked after it.

Reading of the pressures (docs/kinematics.md, "Pressures"):

* ``p_0``: the *differential* pressure a chamber needs, inside minus the surrounding water. The
  calibration (Fig. 5) maps it to a length; it does not depend on depth.
* ``p_d = p_0 + rho g h``: the channel command at depth ``h``, a gauge pressure (above
  atmosphere), which is what the driver delivers and what its 500 kPa per-channel maximum
  limits. The water outside a chamber at depth h is at atmosphere + rho g h, so the chamber
  still sees ``p_0``.

After compensation two limits are checked and a violation raises :class:`PressureLimitError`
(never clipped): the channel maximum on ``p_d`` and the chamber's maximum differential pressure on
``p_0``. Deep water therefore refuses large targets first, then everything (at 500 kPa /
(1025 kg/m^3 * g) = 49.7 m even a zero differential needs more than the driver has).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

G0 = 9.80665  # standard gravity, m/s^2
SEAWATER_DENSITY = 1025.0  # kg/m^3, the paper's value
CHANNEL_MAX_PA = 500e3  # per-channel maximum of the pneumatic driver (gauge)
#: Maximum differential pressure of the bending and elongation chambers of the default
#: (simulated) arm; equal to the shipped calibration's ratings.
DIFFERENTIAL_MAX_PA = (150e3, 150e3, 150e3, 150e3)
#: The depths the arm is meant for: the paper's "shallow water environment (0-50 m)".
WORKING_DEPTH_M = 50.0
#: Water densities Eq. 15 accepts: a fresh-water tank (990) to dense sea water (1050).
DENSITY_RANGE_KG_M3 = (990.0, 1050.0)


def _plain(value: Any) -> str:
    """A number, or the first of an array, as plain text (``-5``, not ``array(-5.)``)."""
    flat = np.asarray(value, float).reshape(-1)
    if flat.size == 1:
        return f"{float(flat[0]):g}"
    more = ", ..." if flat.size > 4 else ""
    return f"[{', '.join(f'{v:g}' for v in flat[:4])}{more}]"


def _above(value: float, cap: float) -> tuple[str, str]:
    """``value`` and ``cap`` as text: the cap exact (``%g``), the value with enough decimals to
    show above it (500.04 kPa over 500 kPa is not "500.0 kPa, above the 500 kPa")."""
    cap_shown = f"{cap:g}"
    for digits in range(1, 7):
        shown = f"{value:.{digits}f}"
        if float(shown) > float(cap_shown):
            return shown, cap_shown
    return f"{value:.6f}", cap_shown


def _floor_below(limit: float, value: float) -> str:
    """``limit`` (< ``value``) rounded down to the fewest decimals that keep it below ``value``:
    the depth shown as allowed is allowed, and differs from the depth refused."""
    for digits in range(1, 7):
        shown = math.floor(limit * 10**digits) / 10**digits
        if shown < value:
            return f"{shown:.{digits}f}"
    return f"{limit:.6f}"


class PressureLimitError(ValueError):
    """A pressure that would exceed a channel or chamber limit after depth compensation.

    Attributes: ``limit`` (``"channel maximum"`` or ``"chamber differential maximum"``),
    ``channel`` (index on the last axis), ``index`` (index of the sample in the batch, a tuple,
    ``()`` for a single sample), ``value_pa``, ``max_pa``, ``depth_m`` and ``max_depth_m`` (the
    deepest depth at which this sample would be allowed, None if none).
    """

    def __init__(
        self,
        message: str,
        *,
        limit: str,
        channel: int,
        index: tuple,
        value_pa: float,
        max_pa: float,
        depth_m: float,
        max_depth_m: float | None,
    ) -> None:
        super().__init__(message)
        self.limit = limit
        self.channel = channel
        self.index = index
        self.value_pa = value_pa
        self.max_pa = max_pa
        self.depth_m = depth_m
        self.max_depth_m = max_depth_m


CHANNEL_NAMES = ("bending chamber 1", "bending chamber 2", "bending chamber 3", "elongation")


@dataclass(frozen=True, slots=True)
class DepthCompensation:
    """Eq. 15 with the limits of the driver and the chambers.

    Attributes:
        density_kg_m3: water density (1025 sea water; 1000 for a fresh-water tank).
        gravity_m_s2: g.
        channel_max_pa: driver maximum per channel, gauge (500 kPa).
        differential_max_pa: maximum differential pressure per channel, broadcast against the
            last axis of the pressures (default: the 4 channels bending x3, elongation).
    """

    density_kg_m3: float = SEAWATER_DENSITY
    gravity_m_s2: float = G0
    channel_max_pa: float = CHANNEL_MAX_PA
    differential_max_pa: tuple[float, ...] = DIFFERENTIAL_MAX_PA

    def __post_init__(self) -> None:
        if not (self.density_kg_m3 > 0 and math.isfinite(self.density_kg_m3)):
            raise ValueError(f"density_kg_m3 must be positive, got {self.density_kg_m3!r}")
        if not (self.gravity_m_s2 > 0 and self.channel_max_pa > 0):
            raise ValueError("gravity_m_s2 and channel_max_pa must be positive")
        if not self.differential_max_pa or any(v <= 0 for v in self.differential_max_pa):
            raise ValueError("differential_max_pa must be positive values")

    @classmethod
    def from_calibration(cls, calibration: Any, **kwargs: Any) -> DepthCompensation:
        """Differential limits taken from a :class:`~shared.kinematics.calibration.Calibration`."""
        return cls(differential_max_pa=tuple(calibration.differential_limits_pa), **kwargs)

    def hydrostatic_pa(self, depth_m: Any) -> np.ndarray:
        """``rho g h`` (Pa) for depth(s) ``depth_m`` (m, >= 0)."""
        h = np.asarray(depth_m, float)
        bad = ~np.isfinite(h) | (h < 0) if h.size else h.astype(bool)
        if np.any(bad):
            raise ValueError(
                "depth_m must be finite and >= 0 (m below the surface), "
                f"got {_plain(h[bad] if h.ndim else h)}"
            )
        return self.density_kg_m3 * self.gravity_m_s2 * h

    def max_depth_m(self, pressures_pa: Any) -> np.ndarray:
        """Deepest depth (m) at which each sample's highest channel still fits ``channel_max_pa``
        (negative: not even at the surface)."""
        p = np.asarray(pressures_pa, float)
        return (self.channel_max_pa - p.max(axis=-1)) / (self.density_kg_m3 * self.gravity_m_s2)

    def compensate(self, pressures_pa: Any, depth_m: Any) -> np.ndarray:
        """Channel commands ``p_d = p_0 + rho g h`` (Pa, gauge) for differential pressures
        ``pressures_pa`` (..., C) at ``depth_m`` (scalar or broadcastable to the batch shape).

        Raises :class:`PressureLimitError` for the first sample (in C order) with a channel above
        ``channel_max_pa`` or a differential above ``differential_max_pa``, and ValueError for
        negative differential pressures or depths.
        """
        p0 = np.asarray(pressures_pa, float)
        if p0.ndim == 0:
            raise ValueError("pressures_pa must have a channel axis, shape (..., C)")
        if not np.all(np.isfinite(p0)):
            raise ValueError("pressures_pa must be finite")
        if np.any(p0 < 0):
            raise ValueError("differential pressures must be >= 0 Pa (a chamber cannot pull)")
        limits = np.asarray(self.differential_max_pa, float)
        if limits.size not in (1, p0.shape[-1]):
            raise ValueError(
                f"{p0.shape[-1]} channels but {limits.size} differential limits "
                "(DepthCompensation.differential_max_pa)"
            )
        h = np.asarray(depth_m, float)
        head = self.hydrostatic_pa(h)
        head_b = head[..., None] if head.ndim else head
        pd = p0 + head_b
        over_diff = p0 > limits * (1 + 1e-12)
        over_chan = pd > self.channel_max_pa * (1 + 1e-12)
        for bad, limit in (
            (over_diff, "chamber differential maximum"),
            (over_chan, "channel maximum"),
        ):
            if np.any(bad):
                raise self._error(bad, limit, p0, pd, np.broadcast_to(h, pd.shape[:-1]), limits)
        return pd

    def _error(self, bad, limit, p0, pd, h, limits) -> PressureLimitError:
        flat = np.argmax(bad.reshape(-1))
        idx = np.unravel_index(flat, bad.shape)
        sample, channel = tuple(int(i) for i in idx[:-1]), int(idx[-1])
        name = CHANNEL_NAMES[channel] if pd.shape[-1] == 4 else f"channel {channel}"
        depth = float(h[sample]) if h.ndim else float(h)
        max_depth = float(self.max_depth_m(p0[sample]))
        where = f"sample {', '.join(str(i) for i in sample)}: " if sample else ""
        if limit == "channel maximum":
            value, cap = float(pd[idx]), self.channel_max_pa
            shown, cap_shown = _above(value / 1e3, cap / 1e3)
            msg = (
                f"{where}{name} needs {shown} kPa at {depth:g} m depth "
                f"({float(p0[idx]) / 1e3:.1f} kPa differential + {(value - float(p0[idx])) / 1e3:.1f} kPa "
                f"water head), above the {cap_shown} kPa channel maximum; "
                + (
                    f"allowed down to {_floor_below(max_depth, depth)} m"
                    if max_depth >= 0
                    else "not allowed at any depth"
                )
            )
        else:
            value = float(p0[idx])
            cap = float(limits.reshape(-1)[channel if limits.size > 1 else 0])
            shown, cap_shown = _above(value / 1e3, cap / 1e3)
            msg = (
                f"{where}{name} needs a differential of {shown} kPa, above the chamber's "
                f"{cap_shown} kPa chamber differential maximum"
            )
        return PressureLimitError(
            msg,
            limit=limit,
            channel=channel,
            index=sample,
            value_pa=value,
            max_pa=cap,
            depth_m=depth,
            max_depth_m=max_depth if max_depth >= 0 else None,
        )

    def differential(self, channel_pa: Any, depth_m: Any) -> np.ndarray:
        """Inverse of :meth:`compensate` (no limit checks): ``p_0 = p_d - rho g h``."""
        pd = np.asarray(channel_pa, float)
        head = self.hydrostatic_pa(depth_m)
        return pd - (head[..., None] if np.ndim(head) else head)


DEFAULT_COMPENSATION = DepthCompensation()

# arm_mount (x forward, y port, z up) -> base_link (FRD): a rotation of pi about x
_BODY_FROM_ARM = np.array([1.0, -1.0, -1.0])


def depth_below_m(offset_body_m: Any, roll_rad: float, pitch_rad: float) -> np.ndarray:
    """How far below the vehicle's reference point (m, positive down) a point of the vehicle
    at ``offset_body_m`` (..., 3) in base_link (FRD, m) is when the vehicle is rolled and
    pitched (ArduPilot's Euler angles, rad; yaw does not change depth): the z (down) component
    of ``R_y(pitch) R_x(roll) offset``, ``-sin(p) x + cos(p) sin(r) y + cos(p) cos(r) z``."""
    x, y, z = np.moveaxis(np.asarray(offset_body_m, float), -1, 0)
    cr, sr, cp, sp = np.cos(roll_rad), np.sin(roll_rad), np.cos(pitch_rad), np.sin(pitch_rad)
    return -sp * x + cp * sr * y + cp * cr * z


def tip_depth_m(
    vehicle_depth_m: float,
    roll_rad: float,
    pitch_rad: float,
    mount_m: Any,
    tip_arm_m: Any = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """The depth (m, positive down) of the arm's tip ``tip_arm_m`` (..., 3, arm_mount frame: z
    up, y port) on a mount at ``mount_m`` (base_link, FRD) of a vehicle at ``vehicle_depth_m``
    with attitude ``roll_rad``/``pitch_rad``: the vehicle's depth plus the rotated offset of
    mount + tip (``tip_arm_m`` = 0: the mount's own depth). Not clipped at the surface.

    Eq. 15 takes this depth: ``p_d = p_0 + rho g h_tip`` (pitched nose down, the tip of an arm
    under the bow is deeper than the vehicle's depth sensor by more than its height below it)."""
    offset = np.asarray(mount_m, float) + np.asarray(tip_arm_m, float) * _BODY_FROM_ARM
    return float(vehicle_depth_m) + depth_below_m(offset, roll_rad, pitch_rad)


def compensate(
    pressures_pa: Any, depth_m: Any, compensation: DepthCompensation | None = None
) -> np.ndarray:
    """:meth:`DepthCompensation.compensate` with the default (sea water, 500 kPa) settings."""
    return (compensation or DEFAULT_COMPENSATION).compensate(pressures_pa, depth_m)
