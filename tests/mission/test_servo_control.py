"""Visual servoing's controller (services/sequencer/pick/servo_control.py) against a simple
plant: an arm whose true tip is off its model by a constant bias, that takes time to reach each
goal, seen by a camera at 2 frames per second whose frames arrive a frame late, each measured
with noise. No Zenoh: the controller is pure."""

import math

import numpy as np
import pytest

from services.sequencer.pick.servo_control import ServoController

FRAME_S = 0.5  # the sim's top camera: 2 fps
MOVE_S = 0.4  # a correction's duration
NOISE_M = 0.0015  # the measurement's noise (1 sigma, per axis)


def servo(bias_m, seed: int, target=(0.0, 0.0), noise_m=NOISE_M, scale=0.87):
    """Run the loop; returns (the true error when it closed, the controller)."""
    rng = np.random.default_rng(seed)
    ctl = ServoController((target[0], target[1], -0.3))
    tip = np.asarray(target, float) + bias_m  # the arm at its first goal, off by the bias
    goal = np.asarray(target, float)
    t, moving_until = 0.0, -1.0
    pending = []  # frames taken, delivered one frame later
    for _ in range(200):
        t += FRAME_S
        if t < moving_until:  # part way: the camera sees the arm between goals
            seen = tip + 0.5 * (goal + bias_m - tip)
        else:
            tip = goal + bias_m
            seen = tip
        # the perception measures a little short (the tip's finger model) and noisily
        offset = scale * (np.asarray(target) - seen) + rng.normal(0.0, noise_m, 2)
        pending.append((t, tuple(offset)))
        if len(pending) < 2:
            continue
        taken_s, measured = pending.pop(0)
        step = ctl.update(taken_s, measured)
        if step.done:
            return float(np.hypot(*(np.asarray(target) - tip))), ctl
        if step.move:
            goal = np.asarray(step.goal_m[:2])
            moving_until = t + MOVE_S
            ctl.settled(moving_until)
    raise AssertionError("never closed")


@pytest.mark.parametrize("seed", range(10))
def test_converges_from_30_mm_to_under_5_mm(seed):
    angle = 2 * math.pi * seed / 10
    bias = 0.03 * np.array([math.cos(angle), math.sin(angle)])
    err, ctl = servo(bias, seed)
    assert err < 0.005, (err, ctl.moves)
    assert 1 <= ctl.moves <= 6


def test_already_there_closes_without_moving():
    err, ctl = servo(np.zeros(2), 3, noise_m=0.0005)
    assert err < 0.005 and ctl.moves == 0


def test_frames_from_before_the_arm_settled_are_not_used():
    ctl = ServoController((0.0, 0.0, -0.3))
    first = ctl.update(1.0, (0.03, 0.0))
    assert first.move and first.goal_m[0] == pytest.approx(0.024)
    # the next frame was taken while the arm moved: skipped, the goal is kept
    assert ctl.update(1.5, (0.03, 0.0)).detail == "stale"
    ctl.settled(2.0)
    assert ctl.update(1.9, (0.03, 0.0)).detail == "stale"
    assert ctl.update(2.5, (0.006, 0.0)).move


def test_steps_and_total_are_bounded_and_it_gives_up():
    ctl = ServoController((0.0, 0.0, -0.3), max_moves=3, max_step_m=0.02, max_total_m=0.05)
    t = 0.0
    for _ in range(3):
        t += 1.0
        step = ctl.update(t, (0.5, 0.0))  # a wild measurement
        ctl.settled(t + 0.1)
    assert step.goal_m[0] == pytest.approx(0.05)  # 3 steps of 0.02, capped at 0.05 in all
    last = ctl.update(t + 1.0, (0.5, 0.0))
    assert last.done and "after 3 moves" in last.detail


def test_the_feedforward_carries_the_vehicles_motion():
    ctl = ServoController((0.0, 0.0, -0.3))
    step = ctl.update(1.0, (0.01, 0.0), feedforward_m=(0.0, 0.004))
    assert step.goal_m[:2] == pytest.approx((0.008, 0.004))
