"""Regression (found by the command fuzzer, tests/deploy): a far but finite target or arc
centre is refused before its path is sampled — it used to allocate the whole path first
(MemoryError, "internal error" on manipulator/cmd/goto, or seconds of a blocked control loop)."""

import time
import tracemalloc

import pytest

from services.manipulator import PARAMS
from services.manipulator.controller import ArmController, Refused
from services.manipulator.service import build_controller


def make() -> ArmController:
    ctrl = build_controller(PARAMS.defaults())
    ctrl.set_link("connected")
    ctrl.set_depth(1.0, 0.0)
    return ctrl


def refused_cheaply(call) -> str:
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(Refused, match="exceeds the limit") as exc:
            call()
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 1.0
    assert peak < 20e6, f"{peak / 1e6:.0f} MB allocated to refuse it"
    return str(exc.value)


@pytest.mark.parametrize("far_m", [1e4, 1e9, 1e300])
def test_goto_to_a_far_point_is_refused_before_sampling(far_m):
    ctrl = make()
    reason = refused_cheaply(lambda: ctrl.goto([far_m, 0.0, -far_m], 0.0, 0.1))
    assert "points" in reason and "m at 0.5 mm spacing" in reason


def test_far_polyline_and_arc_centre_are_refused_before_sampling():
    ctrl = make()
    tip = list(ctrl.point_m)
    refused_cheaply(
        lambda: ctrl.trajectory(
            "polyline", [tip, [0.0, 0.0, -0.3], [0.0, 1e8, -0.3]], 0.02, 0.1, spacing_m=5e-4
        )
    )
    refused_cheaply(
        lambda: ctrl.trajectory(
            "arc",
            [[0.02, 0.0, -0.3], [0.0, 0.02, -0.3]],
            0.02,
            0.1,
            spacing_m=5e-4,
            center_xy_m=(1e9, 1e9),
            clockwise=False,  # the long way round a centre a million km away
        )
    )
    _, short = ctrl.trajectory(  # the short way: nearly a straight 28 mm line, planned
        "arc",
        [[0.02, 0.0, -0.3], [0.0, 0.02, -0.3]],
        0.02,
        0.1,
        spacing_m=5e-4,
        center_xy_m=(1e9, 1e9),
        clockwise=True,
    )
    assert 50 < len(short) < 200


def test_a_near_arc_is_still_planned():
    ctrl = make()
    cid, motion = ctrl.trajectory(
        "arc", [[0.02, 0.0, -0.3], [0.0, 0.02, -0.3]], 0.02, 0.1, spacing_m=5e-4
    )
    assert cid > 0 and len(motion) > 10
