"""The teleop core: sticks -> MANUAL_CONTROL axes, staleness, buttons, arm mode."""

from __future__ import annotations

import numpy as np
import pytest

from services.teleop.core import ButtonTracker, TeleopCore, to_manual
from services.teleop.pad import DISCONNECTED, PadState

NEUTRAL = (0, 0, 500, 0)


def pad(serial: int = 1, buttons=(), **axes: float) -> PadState:
    return PadState(True, "pad", axes, frozenset(buttons), serial)


def live(core: TeleopCore, t: float = 0.0) -> float:
    """Connect a centred pad and wait out the recentre time; returns the time after."""
    core.step(pad(), t)
    core.step(pad(), t + core.recentre_s + 0.01)
    assert not core.recentre_required
    return t + core.recentre_s + 0.02


def test_to_manual_ranges():
    assert to_manual(0, 0, 0, 0) == NEUTRAL
    assert to_manual(1, -1, 1, -1) == (1000, -1000, 1000, -1000)
    assert to_manual(2, 0, -3, 0) == (1000, 0, 0, 0)
    assert to_manual(0.5, 0, -0.5, 0) == (500, 0, 250, 0)


def test_cockpit_sticks_to_surge_sway_heave_yaw():
    core = TeleopCore(gain=1.0)
    t = live(core)
    assert core.step(pad(lefty=-1.0), t).manual == (1000, 0, 500, 0)  # up: forward
    assert core.step(pad(leftx=1.0), t).manual == (0, 1000, 500, 0)  # right: sway right
    assert core.step(pad(rightx=-1.0), t).manual == (0, 0, 500, -1000)  # left: yaw left
    assert core.step(pad(righty=-1.0), t).manual == (0, 0, 1000, 0)  # up: ascend
    assert core.step(pad(righty=1.0), t).manual == (0, 0, 0, 0)  # down: descend
    assert core.step(pad(lefty=-0.05, rightx=0.08), t).manual == NEUTRAL  # deadzone


def test_gain_scales_and_steps_within_bounds():
    core = TeleopCore(gain=0.5)
    t = live(core)
    assert core.step(pad(lefty=-1.0), t).manual[0] == 500
    for i in range(8):
        core.step(pad(buttons={"dpup"}), t + 0.1 * i)
        core.step(pad(), t + 0.1 * i + 0.05)
    assert core.gain == 1.0
    assert core.step(pad(lefty=-1.0), t + 1).manual[0] == 1000
    for i in range(15):
        core.step(pad(buttons={"dpdown"}), t + 2 + 0.1 * i)
        core.step(pad(), t + 2 + 0.1 * i + 0.05)
    assert core.gain == pytest.approx(0.1)


def test_disconnect_is_neutral_and_a_reconnected_stale_stick_is_ignored():
    core = TeleopCore(gain=1.0, recentre_s=0.2)
    t = live(core)
    assert core.step(pad(lefty=-1.0), t).manual[0] == 1000
    step = core.step(DISCONNECTED, t + 0.01)
    assert step.manual == NEUTRAL and any("disconnected" in e for e in step.events)
    # Cockpit 2863: the pad comes back reporting the old deflection
    for i in range(50):
        assert core.step(pad(serial=2, lefty=-1.0), t + 0.1 + 0.02 * i).manual == NEUTRAL
    assert core.recentre_required
    # centred, but not for long enough yet
    assert core.step(pad(serial=2), t + 2.0).manual == NEUTRAL
    assert core.step(pad(serial=2, lefty=-1.0), t + 2.1).manual == NEUTRAL
    core.step(pad(serial=2), t + 2.2)
    step = core.step(pad(serial=2), t + 2.45)
    assert "sticks centred: input live" in step.events
    assert core.step(pad(serial=2, lefty=-1.0), t + 2.5).manual[0] == 1000


def test_a_new_serial_without_a_gap_also_needs_centring():
    core = TeleopCore(gain=1.0)
    t = live(core)
    assert core.step(pad(lefty=-1.0), t).manual[0] == 1000
    assert core.step(pad(serial=7, lefty=-1.0), t + 0.01).manual == NEUTRAL


def test_buttons_press_and_hold():
    bt = ButtonTracker({"y": "toggle_mode", "start": "arm"}, hold_s=1.0)
    assert bt.update(frozenset({"y"}), 0.0) == ["toggle_mode"]
    assert bt.update(frozenset({"y"}), 0.5) == []  # once per press
    assert bt.update(frozenset(), 0.6) == []
    assert bt.update(frozenset({"y"}), 0.7) == ["toggle_mode"]
    assert bt.update(frozenset({"start"}), 1.0) == []
    assert bt.update(frozenset({"start"}), 1.99) == []
    assert bt.update(frozenset({"start"}), 2.0) == ["arm"]
    assert bt.update(frozenset({"start"}), 5.0) == []  # once per hold
    assert bt.update(frozenset(), 5.1) == []
    assert bt.update(frozenset({"start"}), 5.2) == []
    assert bt.update(frozenset(), 5.9) == []  # released before the second
    # held at connection: ignored until released
    bt.reset(frozenset({"start", "y"}))
    assert bt.update(frozenset({"start", "y"}), 10.0) == []
    assert bt.update(frozenset({"start", "y"}), 12.0) == []
    assert bt.update(frozenset(), 12.1) == []
    assert bt.update(frozenset({"y"}), 12.2) == ["toggle_mode"]


def test_buttons_are_ignored_until_the_sticks_are_live():
    core = TeleopCore()
    step = core.step(pad(buttons={"y"}), 0.0)
    assert step.actions == [] and core.mode == "vehicle"
    step = core.step(pad(buttons={"y"}), 1.0)
    assert step.actions == []  # held since the connection: needs a release
    core.step(pad(), 1.1)
    assert core.step(pad(buttons={"y"}), 1.2).actions == ["toggle_mode"]
    assert core.mode == "arm"


def test_arm_mode_velocity_triggers_and_neutral_vehicle():
    core = TeleopCore(gain=1.0, arm_speed_m_s=0.05)
    t = live(core)
    core.step(pad(buttons={"y"}), t)
    assert core.mode == "arm"
    step = core.step(pad(lefty=-1.0, leftx=1.0, righty=-1.0), t + 0.1)
    assert step.manual == NEUTRAL
    assert np.allclose(step.arm_velocity_m_s, [0.05, -0.05, 0.05])  # forward, starboard, up
    assert core.step(pad(righttrigger=0.7), t + 0.2).gripper == "close"
    assert core.step(pad(righttrigger=0.7), t + 0.3).gripper is None  # once per pull
    assert core.step(pad(righttrigger=0.3), t + 0.4).gripper is None  # hysteresis: still held
    assert core.step(pad(righttrigger=0.1), t + 0.5).gripper is None  # released
    assert core.step(pad(lefttrigger=1.0), t + 0.6).gripper == "open"
    # a trigger held while switching modes acts only after a release
    core.step(pad(buttons={"y"}, righttrigger=1.0), t + 0.7)
    assert core.mode == "vehicle"
    core.step(pad(righttrigger=1.0), t + 0.8)
    core.step(pad(buttons={"y"}, righttrigger=1.0), t + 0.9)
    assert core.mode == "arm"
    assert core.step(pad(righttrigger=1.0), t + 1.0).gripper is None
    core.step(pad(), t + 1.1)
    assert core.step(pad(righttrigger=1.0), t + 1.2).gripper == "close"
