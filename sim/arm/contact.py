"""The soft gripper's contact model (pure): does a grasp hold, given how it was made?

A deliberately simple, documented model for the simulated world and the mission tests:

- position: the gripper tolerates an offset between its axis and the animal's centre at
  closing; the paper (after Hao et al. 2018) grasped reliably within 13.4 mm for its animals.
  The tolerance scales with the animal's size (sqrt(size / 80 mm), within 0.6..1.4 x); within
  it the position costs little (>= 92 % at the tolerance), past it the success falls off
  logistically (half at 1.25 x the tolerance, ~8 % at 1.5 x);
- size: the open gripper spans ``MAX_SIZE_M``; bigger animals do not fit, very small ones slip;
- stiffness (0 soft, e.g. a sea cucumber .. 1 rigid, e.g. a scallop or an urchin): the soft
  fingers conform around soft bodies, rigid round ones slip a little more;
- current (m/s): moves the animal and the arm while closing;
- the gripper must actually be closed (closure 0..1 from sim/arm/truth).

The base success of a perfect grasp is 0.9 (the paper: more than 80 % in the field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BASE_SUCCESS = 0.9
TOLERANCE_M = 0.0134  # at the reference size
REFERENCE_SIZE_M = 0.08
MIN_SIZE_M = 0.02
MAX_SIZE_M = 0.15
CLOSED = 0.9  # closure above which the gripper holds


@dataclass(frozen=True)
class GraspOutcome:
    success: bool
    probability: float
    reason: str  # why it failed (the weakest factor), "" on success


def grasp_factors(
    position_error_m: float,
    animal_size_m: float,
    stiffness: float,
    current_m_s: float = 0.0,
    closure: float = 1.0,
) -> dict[str, float]:
    """Each factor of the success probability, 0..1 (see the module docstring)."""
    values = (position_error_m, animal_size_m, stiffness, current_m_s, closure)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"grasp inputs must be finite, got {values}")
    if position_error_m < 0 or animal_size_m <= 0 or current_m_s < 0:
        raise ValueError("position error and current must be >= 0 and the size > 0")
    if not 0.0 <= stiffness <= 1.0:
        raise ValueError(f"stiffness must be in 0..1, got {stiffness}")
    scale = min(max(math.sqrt(animal_size_m / REFERENCE_SIZE_M), 0.6), 1.4)
    tol = TOLERANCE_M * scale
    if animal_size_m > MAX_SIZE_M:
        size = 0.0
    elif animal_size_m < MIN_SIZE_M:
        size = 0.3
    else:
        size = 1.0
    return {
        "position": 1.0 / (1.0 + math.exp((position_error_m - 1.25 * tol) / (0.1 * tol))),
        "size": size,
        "stiffness": 1.0 - 0.15 * stiffness,
        "current": 1.0 / (1.0 + (current_m_s / 0.4) ** 2),
        "closure": 1.0 if closure >= CLOSED else 0.0,
    }


def grasp_probability(
    position_error_m: float,
    animal_size_m: float,
    stiffness: float,
    current_m_s: float = 0.0,
    closure: float = 1.0,
) -> float:
    """Probability that a grasp made this way holds."""
    f = grasp_factors(position_error_m, animal_size_m, stiffness, current_m_s, closure)
    return BASE_SUCCESS * math.prod(f.values())


def grasp(
    position_error_m: float,
    animal_size_m: float,
    stiffness: float,
    current_m_s: float = 0.0,
    closure: float = 1.0,
    rng: np.random.Generator | None = None,
) -> GraspOutcome:
    """Draw one grasp outcome (``rng`` seeds it; default: a fresh generator)."""
    f = grasp_factors(position_error_m, animal_size_m, stiffness, current_m_s, closure)
    p = BASE_SUCCESS * math.prod(f.values())
    draw = (rng or np.random.default_rng()).random()
    if draw < p:
        return GraspOutcome(True, p, "")
    weakest = min(f, key=f.get)
    reasons = {
        "position": f"gripper {position_error_m * 1e3:.1f} mm off the animal's centre",
        "size": f"animal of {animal_size_m * 1e3:.0f} mm does not fit the gripper",
        "stiffness": "the animal slipped out",
        "current": f"a {current_m_s:.2f} m/s current moved the animal",
        "closure": f"gripper not closed (closure {closure:.2f})",
    }
    return GraspOutcome(False, p, reasons[weakest] if f[weakest] < 0.95 else "the grasp slipped")
