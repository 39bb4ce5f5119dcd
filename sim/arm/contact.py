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
- current (m/s, the water's speed past the arm): the soft arm is a cantilever in cross flow.
  Its drag per length ``0.5 rho Cd D v^2`` bends it by ``q L^4 / (8 EI)`` at the tip
  (``arm_drag_deflection_m``: 0.4 mm at 0.2 m/s, 11 mm at 1 m/s, 42 mm at 2 m/s). sim.arm adds the steady
  deflection to the true tip (a camera sees it, dead reckoning does not); the gusts make it
  swing by ``2 * gust_fraction`` of it while the fingers close, and that unsteady part is the
  current's factor: ``1 / (1 + (swing / tolerance)^2)``;
- burial (0..1 of the body under sand): the fingers must dig under the body, so the palm must
  close deeper (``burial_reach_m``: the band of good palm heights moves down by
  ``BURIAL_REACH`` of the buried height) and close further: the closure needed rises from
  ``CLOSED`` to 1 as the burial goes to ``FULL_CLOSURE_BURIAL``;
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
BURIAL_REACH = 0.5  # the palm must close this fraction of the buried height deeper
FULL_CLOSURE_BURIAL = 0.5  # a body buried this deep needs the gripper fully closed
# the arm as a cantilever in cross flow (Gong et al. 2019: 300 mm of soft arm, 34 mm across)
ARM_LENGTH_M = 0.30
ARM_DIAMETER_M = 0.034
ARM_DRAG_COEFFICIENT = 1.2  # a cylinder in cross flow (Re ~ 1e4..1e5)
# effective EI of the pressurised, fibre-reinforced and tendon-wrapped segments (an assumed
# figure: the paper gives no stiffness; it makes the arm bend ~1 cm at 1 m/s, ~4 cm at 2 m/s)
ARM_BENDING_STIFFNESS_NM2 = 2.0
WATER_DENSITY_KG_M3 = 1025.0
DEFAULT_GUST_FRACTION = 0.25


def arm_drag_deflection_m(current_m_s: float, length_m: float = ARM_LENGTH_M) -> float:
    """Steady tip deflection (m, along the flow) of the arm in a cross flow of this speed:
    uniform drag per length on a cantilever, ``q L^4 / (8 EI)``."""
    q = 0.5 * WATER_DENSITY_KG_M3 * ARM_DRAG_COEFFICIENT * ARM_DIAMETER_M * current_m_s**2
    return q * length_m**4 / (8.0 * ARM_BENDING_STIFFNESS_NM2)


def drag_offset_arm_m(points_arm_m: np.ndarray, flow_arm_m_s: tuple[float, float]) -> np.ndarray:
    """The arm's points (n, 3, arm frame) bent along the horizontal flow past them (arm frame
    x, y, m/s): each point moves by the cantilever's deflection at its depth below the mount,
    ``w(s) = w_tip * s^2 (6 - 4 s + s^2) / 3`` with ``s`` its depth over the arm's length."""
    pts = np.asarray(points_arm_m, float)
    speed = math.hypot(*flow_arm_m_s)
    if speed < 1e-6 or pts.size == 0:
        return pts.copy()
    s = np.clip(-pts[..., 2] / ARM_LENGTH_M, 0.0, 1.0)
    w = arm_drag_deflection_m(speed) * s**2 * (6.0 - 4.0 * s + s**2) / 3.0
    out = pts.copy()
    out[..., 0] += w * flow_arm_m_s[0] / speed
    out[..., 1] += w * flow_arm_m_s[1] / speed
    return out


def burial_reach_m(burial: float, height_m: float) -> float:
    """How much deeper (m) than over an unburied body the palm must close."""
    return BURIAL_REACH * min(max(burial, 0.0), 1.0) * height_m


def closure_needed(burial: float) -> float:
    """The closure (0..1) the fingers need to hold a body this far buried."""
    return CLOSED + (1.0 - CLOSED) * min(max(burial, 0.0) / FULL_CLOSURE_BURIAL, 1.0)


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
    burial: float = 0.0,
    gust_fraction: float = DEFAULT_GUST_FRACTION,
) -> dict[str, float]:
    """Each factor of the success probability, 0..1 (see the module docstring)."""
    values = (position_error_m, animal_size_m, stiffness, current_m_s, closure, burial)
    if not all(math.isfinite(v) for v in (*values, gust_fraction)):
        raise ValueError(f"grasp inputs must be finite, got {values}")
    if position_error_m < 0 or animal_size_m <= 0 or current_m_s < 0 or gust_fraction < 0:
        raise ValueError("position error, current and gusts must be >= 0 and the size > 0")
    if not 0.0 <= stiffness <= 1.0 or not 0.0 <= burial <= 1.0:
        raise ValueError(f"stiffness and burial must be in 0..1, got {stiffness}, {burial}")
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
        "current": 1.0 / (1.0 + (current_swing_m(current_m_s, gust_fraction) / tol) ** 2),
        "closure": 1.0 if closure >= closure_needed(burial) - 1e-9 else 0.0,
    }


def current_swing_m(current_m_s: float, gust_fraction: float = DEFAULT_GUST_FRACTION) -> float:
    """How far (m) the gusts swing the arm's tip about its steady deflection while closing."""
    return 2.0 * gust_fraction * arm_drag_deflection_m(current_m_s)


def grasp_probability(
    position_error_m: float,
    animal_size_m: float,
    stiffness: float,
    current_m_s: float = 0.0,
    closure: float = 1.0,
    burial: float = 0.0,
    gust_fraction: float = DEFAULT_GUST_FRACTION,
) -> float:
    """Probability that a grasp made this way holds."""
    f = grasp_factors(
        position_error_m, animal_size_m, stiffness, current_m_s, closure, burial, gust_fraction
    )
    return BASE_SUCCESS * math.prod(f.values())


def grasp(
    position_error_m: float,
    animal_size_m: float,
    stiffness: float,
    current_m_s: float = 0.0,
    closure: float = 1.0,
    rng: np.random.Generator | None = None,
    burial: float = 0.0,
    gust_fraction: float = DEFAULT_GUST_FRACTION,
) -> GraspOutcome:
    """Draw one grasp outcome (``rng`` seeds it; default: a fresh generator)."""
    f = grasp_factors(
        position_error_m, animal_size_m, stiffness, current_m_s, closure, burial, gust_fraction
    )
    p = BASE_SUCCESS * math.prod(f.values())
    draw = (rng or np.random.default_rng()).random()
    if draw < p:
        return GraspOutcome(True, p, "")
    weakest = min(f, key=f.get)
    reasons = {
        "position": f"gripper {position_error_m * 1e3:.1f} mm off the animal's centre",
        "size": f"animal of {animal_size_m * 1e3:.0f} mm does not fit the gripper",
        "stiffness": "the animal slipped out",
        "current": f"a {current_m_s:.2f} m/s current swung the arm "
        f"{current_swing_m(current_m_s, gust_fraction) * 1e3:.0f} mm",
        "closure": f"gripper not closed enough (closure {closure:.2f}, "
        f"{closure_needed(burial):.2f} needed)",
    }
    return GraspOutcome(False, p, reasons[weakest] if f[weakest] < 0.95 else "the grasp slipped")
