"""Arm geometry, frame and reach limits of the opposite-bending-and-extension soft arm.

Frame (see docs/kinematics.md): origin at the arm mount, x and y horizontal, z up; the arm hangs
towards -z. Azimuths are measured about +z from +x (counter-clockwise seen from above), so the
bending direction of a target is ``phi = atan2(y, x)``. Each bending segment has three chambers at
90, 210 and 330 degrees (the angles implied by the paper's Eq. 12 and 14); segment 2 is mounted
turned by 180 degrees, so its chamber j sits opposite chamber j of segment 1, has the same length
and takes the same pressure (Eq. 4-6).

All values are SI (m, rad). Nothing here does I/O.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Chamber azimuths (rad) of chambers 1, 2, 3 of bending segment 1 (Eq. 12 and 14).
CHAMBER_ANGLES_RAD: tuple[float, float, float] = (math.pi / 2, 7 * math.pi / 6, 11 * math.pi / 6)
_COS_B = tuple(math.cos(b) for b in CHAMBER_ANGLES_RAD)
_SIN_B = tuple(math.sin(b) for b in CHAMBER_ANGLES_RAD)

#: Slack allowed on every limit check (m for lengths, rad for angles, 1 for strain), so points
#: computed exactly on the workspace boundary count as reachable despite rounding.
LIMIT_TOLERANCE = 1e-10

#: Names of the reach limits, as used in :class:`~shared.kinematics.UnreachableError`.
LIMIT_BENDING = "bending angle"
LIMIT_STRAIN = "chamber strain"
LIMIT_ELONGATION = "elongation range"


@dataclass(frozen=True, slots=True)
class ArmGeometry:
    """Geometry and limits of the two-bending-segment + elongation-segment soft arm.

    The default is the paper's prototype (soft arm 34 mm in diameter), with the segment split
    chosen so that the Fig. 8 line and arc lie inside the workspace (docs/kinematics.md explains
    the numbers): two bending segments of 100 mm, an elongation segment of 60-140 mm (the arm is
    260 mm at rest, the paper's 300 mm at mid-stroke, 340 mm fully extended), chambers measured
    at the surface (d = 17 mm), bending up to 135 deg and 60 % chamber strain, and a 60 mm
    gripper.

    Attributes:
        bending_length_m: initial (unpressurised) length of every bending chamber, which is also
            the rest length of each bending segment (``l_init`` of Eq. 12).
        chamber_offset_m: ``d`` of Eq. 1-3/12/14: distance of the measured chamber line from the
            arm axis (the paper measures surface lengths, so d is the arm radius).
        elongation_min_m, elongation_max_m: range of the elongation segment length ``l_e``.
        max_bending_rad: largest bending angle ``theta`` of one bending segment.
        max_chamber_strain: largest ``(l - l_init) / l_init`` of any bending chamber.
        tool_offset_m: distance below the end of the elongation segment of the point that
            ``forward``/``inverse`` call the tip. 0 (the default) is the paper's reading: Eq. 14
            (``l_e = -2 r sin(theta) - z``) has no gripper term, so the tip is the gripper mount.
        gripper_length_m: length of the gripper, drawn below the arm (plots only).
        diameter_m: arm diameter (plots only).
    """

    bending_length_m: float = 0.100
    chamber_offset_m: float = 0.017
    elongation_min_m: float = 0.060
    elongation_max_m: float = 0.140
    max_bending_rad: float = math.radians(135.0)
    max_chamber_strain: float = 0.60
    tool_offset_m: float = 0.0
    gripper_length_m: float = 0.060
    diameter_m: float = 0.034

    def __post_init__(self) -> None:
        for name in ("bending_length_m", "chamber_offset_m", "elongation_min_m", "diameter_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"ArmGeometry.{name} must be a positive length in m, got {value!r}"
                )
        for name in ("tool_offset_m", "gripper_length_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ArmGeometry.{name} must be >= 0 m, got {value!r}")
        if not (
            math.isfinite(self.elongation_max_m) and self.elongation_max_m > self.elongation_min_m
        ):
            raise ValueError(
                "ArmGeometry.elongation_max_m must exceed elongation_min_m "
                f"({self.elongation_max_m!r} <= {self.elongation_min_m!r})"
            )
        if not (math.isfinite(self.max_chamber_strain) and self.max_chamber_strain > 0):
            raise ValueError(
                f"ArmGeometry.max_chamber_strain must be > 0, got {self.max_chamber_strain!r}"
            )
        if not (0 < self.max_bending_rad <= math.pi):
            raise ValueError(
                f"ArmGeometry.max_bending_rad must be in (0, pi], got {self.max_bending_rad!r}"
            )
        if self.chamber_offset_m > self.bending_length_m:
            raise ValueError("ArmGeometry.chamber_offset_m must not exceed bending_length_m")
        # Eq. 12 + 13 give rho/2 = f(theta) = l_init (1 - cos t)/t + d c (1 - cos t), with
        # c = cos(phi - beta_k) in [0.5, 1]; the inverse needs f increasing on [0, max_bending].
        theta = np.linspace(1e-6, self.max_bending_rad, 2048)
        for c in (0.5, 1.0):
            if np.any(_branch_slope(theta, c, self.bending_length_m, self.chamber_offset_m) <= 0):
                raise ValueError(
                    "ArmGeometry.max_bending_rad is past the monotone branch of Eq. 12-13 "
                    f"(rho stops growing with theta before {math.degrees(self.max_bending_rad):.1f} deg)"
                )

    # --- derived values ------------------------------------------------------------------
    @property
    def rest_length_m(self) -> float:
        """Arm length (mount to tip, straight, unpressurised): ``2 l_init + l_e,min + tool``."""
        return 2 * self.bending_length_m + self.elongation_min_m + self.tool_offset_m

    @property
    def max_chamber_length_m(self) -> float:
        """Longest allowed bending chamber: ``l_init (1 + max_chamber_strain)``."""
        return self.bending_length_m * (1.0 + self.max_chamber_strain)

    def bend_limit_rad(self, phi_rad: Any) -> np.ndarray:
        """Largest reachable bending angle in direction ``phi_rad`` (vectorised).

        It is the smaller of ``max_bending_rad`` and the angle at which the longest chamber reaches
        ``max_chamber_strain``: with chamber k at its initial length, chamber j is
        ``l_init + d theta (c_k - c_j)`` long (Eq. 14), ``c_j = cos(phi - beta_j)``.
        """
        phi = np.asarray(phi_rad, dtype=float)
        c = np.stack([np.cos(phi - b) for b in CHAMBER_ANGLES_RAD])
        spread = c.max(axis=0) - c.min(axis=0)  # in [1.5, sqrt(3)]
        strain_theta = (
            self.max_chamber_strain * self.bending_length_m / (self.chamber_offset_m * spread)
        )
        return np.minimum(self.max_bending_rad, strain_theta)

    # --- (de)serialisation ---------------------------------------------------------------
    def to_dict(self) -> dict[str, float]:
        """Plain dict of the fields (SI units, names carry the units)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ArmGeometry:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown ArmGeometry field(s): {', '.join(unknown)}")
        return cls(**{k: float(v) for k, v in data.items()})

    def replace(self, **changes: float) -> ArmGeometry:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _branch_slope(theta: np.ndarray, c: float, l0: float, d: float) -> np.ndarray:
    """d/dtheta of f(theta) = l0 (1 - cos theta)/theta + d c (1 - cos theta)."""
    return l0 * (theta * np.sin(theta) - (1 - np.cos(theta))) / theta**2 + d * c * np.sin(theta)


DEFAULT_GEOMETRY = ArmGeometry()


def resolve(geometry: ArmGeometry | None) -> ArmGeometry:
    """``geometry`` or the default one."""
    if geometry is None:
        return DEFAULT_GEOMETRY
    if not isinstance(geometry, ArmGeometry):
        raise TypeError(f"geometry must be an ArmGeometry, got {type(geometry).__name__}")
    return geometry
