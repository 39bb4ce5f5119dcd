"""The simulated soft arm's "true" physics (pure): pressures -> chamber lengths -> tip pose.

The true calibration is the model's (shared.kinematics' shipped calibration) distorted the way
a real silicone arm departs from its fitted curve, so the model has a real error to measure (the
paper measured 2.7-13.4 mm with stereo cameras):

- gain error: chamber k behaves as if it saw ``(1 + gain_error[k])`` times its pressure;
- hysteresis: a backlash (play) on each chamber's pressure of half-width ``hysteresis_pa`` plus
  ``hysteresis_fraction`` of the pressure, so a chamber inflating lags the model and a chamber
  deflating stays longer.

The defaults put the model's static error at 1.5 mm on the axis, ~5 mm at 100 mm from it and
<= 4.5 mm along the paper's Fig. 8 line (the paper: 2.7-13.4 mm, and < 6.6 mm for the line).

Pressures are *differential* (inside minus the water outside): the channel's gauge pressure
minus the water head at the arm's true depth. A chamber cannot be shorter than its rest length
(negative differentials collapse it to rest) and stops growing at the top of its calibration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shared.kinematics import ArmGeometry, Calibration, backbone, default_calibration, forward
from shared.kinematics.depth import G0

DEFAULT_GAIN_ERROR = (0.06, -0.02, 0.06, -0.04)


@dataclass
class TrueArm:
    """State of the true arm (the hysteresis remembers where each chamber has been)."""

    calibration: Calibration = field(default_factory=default_calibration)
    geometry: ArmGeometry = field(default_factory=ArmGeometry)
    gain_error: tuple[float, float, float, float] = DEFAULT_GAIN_ERROR
    hysteresis_pa: float = 300.0
    hysteresis_fraction: float = 0.03
    water_density_kg_m3: float = 1025.0
    _play: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        if len(self.gain_error) != 4:
            raise ValueError(
                f"gain_error needs 4 values (bending 1-3, elongation), got {len(self.gain_error)}"
            )
        if self.hysteresis_pa < 0 or not 0 <= self.hysteresis_fraction < 1:
            raise ValueError("hysteresis_pa must be >= 0 and hysteresis_fraction in [0, 1)")
        self._gain = 1.0 + np.asarray(self.gain_error, float)
        self._top = np.array([self.calibration.bending.pressure_pa[-1]] * 3
                             + [self.calibration.elongation.pressure_pa[-1]])  # fmt: skip

    def differential_pa(self, gauge_pa: np.ndarray, depth_m: float) -> np.ndarray:
        """Inside minus outside for channel gauge pressures at the arm's depth (m, >= 0)."""
        head = self.water_density_kg_m3 * G0 * max(depth_m, 0.0)
        return np.asarray(gauge_pa, float) - head

    def lengths(self, differential_pa: np.ndarray) -> np.ndarray:
        """True chamber lengths (l1, l2, l3, le) in m; advances the hysteresis."""
        effective = np.asarray(differential_pa, float)[:4] * self._gain
        h = self.hysteresis_pa + self.hysteresis_fraction * np.abs(effective)
        self._play = np.clip(self._play, effective - h, effective + h)
        return self.calibration.pressures_to_lengths(np.clip(self._play, 0.0, self._top))

    def tip(self, lengths_m: np.ndarray) -> np.ndarray:
        return forward(np.asarray(lengths_m, float), self.geometry)

    def backbone(self, lengths_m: np.ndarray, points_per_segment: int = 8) -> np.ndarray:
        return backbone(np.asarray(lengths_m, float), self.geometry, points_per_segment)


def gripper_closure(differential_pa: float, close_pa: float) -> float:
    """0 (open) .. 1 (fully closed) for the gripper chamber's differential pressure."""
    return float(np.clip(differential_pa / close_pa, 0.0, 1.0))
