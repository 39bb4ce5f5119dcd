"""Shared helpers for the kinematics tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.kinematics import ArmGeometry, forward
from shared.kinematics.workspace import arm_lengths


@pytest.fixture
def geometry() -> ArmGeometry:
    return ArmGeometry()


def reachable_points(g: ArmGeometry, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n random reachable targets (and their lengths), sampled in (phi, theta, l_e)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0.0, 2 * math.pi, n)
    theta = rng.uniform(0.0, 1.0, n) * g.bend_limit_rad(phi)
    le = rng.uniform(g.elongation_min_m, g.elongation_max_m, n)
    lengths = arm_lengths(theta, phi, le, g)
    return forward(lengths, g), lengths
