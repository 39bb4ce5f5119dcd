"""Refusals of the depth compensation name plain numbers and the limits as applied (issue 19)."""

import re

import numpy as np
import pytest

from shared.kinematics.depth import DepthCompensation, PressureLimitError

COMP = DepthCompensation()
RHO_G = COMP.density_kg_m3 * COMP.gravity_m_s2


def test_bad_depth_is_a_plain_number() -> None:
    for depth, shown in (
        (-5.0, "got -5"),
        (np.array([1.0, -2.5]), "got -2.5"),
        (np.nan, "got nan"),
    ):
        with pytest.raises(ValueError, match=shown) as info:
            COMP.hydrostatic_pa(depth)
        assert "array(" not in str(info.value)


def test_channel_limit_message_shows_what_is_applied() -> None:
    p0 = np.array([100e3, 0.0, 0.0, 0.0])
    depth = 400.04e3 / RHO_G  # 500.04 kPa on channel 1: 0.04 kPa over
    with pytest.raises(PressureLimitError) as info:
        COMP.compensate(p0, depth)
    msg = str(info.value)
    assert "needs 500.04 kPa" in msg and "above the 500 kPa channel maximum" in msg
    allowed = float(re.search(r"allowed down to ([0-9.]+) m", msg).group(1))
    shown_depth = float(re.search(r"at ([0-9.]+) m depth", msg).group(1))
    assert allowed < shown_depth  # never "at 40.0 m ... allowed down to 40.0 m"
    assert allowed <= info.value.max_depth_m  # the depth shown as allowed is allowed
    COMP.compensate(p0, allowed)


def test_differential_limit_message_is_above_its_cap() -> None:
    comp = DepthCompensation(differential_max_pa=(150e3,) * 4)
    with pytest.raises(
        PressureLimitError, match=r"differential of 150\.01 kPa, above the chamber's 150 kPa"
    ):
        comp.compensate(np.array([150.01e3, 0.0, 0.0, 0.0]), 0.0)
