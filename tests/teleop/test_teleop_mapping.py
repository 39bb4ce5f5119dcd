"""Input shaping (deadzone, expo, inversion) and the mapping file."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.teleop.mapping import (
    ACTIONS,
    DEFAULT_MAPPING,
    describe,
    load_mapping,
    parse_mapping,
    shape,
)
from shared.config import ConfigError

unit = st.floats(-1.0, 1.0, allow_nan=False)
dz = st.floats(0.0, 0.9)
ex = st.floats(0.0, 1.0)


def test_deadzone_expo_and_ends():
    assert shape([0.0, 0.05, -0.1], 0.1, 0.3).tolist() == [0.0, 0.0, 0.0]
    assert shape([1.0, -1.0, 2.0, -7.0], 0.1, 0.3).tolist() == [1.0, -1.0, 1.0, -1.0]
    # just outside the deadzone it starts from 0: no jump at the edge
    assert shape(0.1001, 0.1, 0.0) == pytest.approx(0.0, abs=1e-3)
    # expo: finer near the centre, same ends
    assert shape(0.5, 0.0, 1.0) == pytest.approx(0.125)
    assert shape(0.5, 0.0, 0.3) == pytest.approx(0.7 * 0.5 + 0.3 * 0.125)
    # per-axis parameters, vectorised
    out = shape([0.5, 0.5, 0.5], [0.0, 0.5, 0.0], [0.0, 0.0, 1.0])
    assert out == pytest.approx([0.5, 0.0, 0.125])


@given(unit, unit, dz, ex)
def test_shaping_is_odd_monotonic_and_bounded(a, b, deadzone, expo):
    lo, hi = sorted((a, b))
    s_lo, s_hi = shape([lo, hi], deadzone, expo)
    assert -1.0 <= s_lo <= s_hi <= 1.0
    assert shape(-a, deadzone, expo) == pytest.approx(-shape(a, deadzone, expo))
    assert abs(shape(a, deadzone, expo)) <= abs(a) + 1e-12


def test_the_default_is_cockpits_rov_mapping():
    v = DEFAULT_MAPPING.vehicle
    assert (v["surge"].axis, v["surge"].invert) == ("lefty", True)  # stick up: forward
    assert (v["sway"].axis, v["sway"].invert) == ("leftx", False)
    assert (v["yaw"].axis, v["yaw"].invert) == ("rightx", False)
    assert (v["heave"].axis, v["heave"].invert) == ("righty", True)  # stick up: up
    b = DEFAULT_MAPPING.buttons
    assert b["start"] == "arm" and b["back"] == "disarm"  # Cockpit B9 / B8
    assert b["x"] == "depth_hold" and b["b"] == "manual"  # B2 / B1
    assert b["dpup"] == "gain_up" and b["dpdown"] == "gain_down"  # B12 / B13
    assert b["leftshoulder"] == "camera_prev" and b["rightshoulder"] == "camera_next"  # B4 / B5
    assert {"toggle_mode", "mission_pause", "mission_abort"} <= set(b.values())
    assert ACTIONS["arm"] and ACTIONS["disarm"] and ACTIONS["mission_abort"]  # held 1 s
    assert DEFAULT_MAPPING.hold_s == 1.0
    # arm mode: stick up moves the gripper forward (+x), right moves it to starboard (-y)
    a = DEFAULT_MAPPING.arm
    assert (a["x"].axis, a["x"].invert, a["y"].axis, a["y"].invert) == (
        "lefty",
        True,
        "leftx",
        True,
    )


def test_a_file_overrides_parts_and_may_use_raw_inputs(tmp_path):
    f = tmp_path / "stick.toml"
    f.write_text(
        "[shaping]\ndeadzone = 0.2\n"
        '[vehicle]\nsurge = { axis = "axis1", invert = true, expo = 0.0 }\nyaw = "axis3"\n'
        '[gripper]\nclose = "button5"\nthreshold = 0.6\n'
        '[buttons]\nbutton7 = "arm"\nhat0up = "gain_up"\na = "none"\n'
        "[timing]\nhold_s = 1.5\n"
    )
    m = load_mapping(f)
    assert m.vehicle["surge"].axis == "axis1" and m.vehicle["surge"].invert
    assert m.vehicle["surge"].deadzone == 0.2 and m.vehicle["surge"].expo == 0.0
    assert m.vehicle["yaw"].axis == "axis3" and m.vehicle["yaw"].deadzone == 0.2
    assert (
        m.vehicle["sway"].axis == "leftx" and m.vehicle["sway"].deadzone == 0.2
    )  # default axis, file shaping
    assert m.gripper_close == "button5" and m.trigger_threshold == 0.6
    assert m.buttons["button7"] == "arm" and m.buttons["hat0up"] == "gain_up"
    assert "a" not in m.buttons and m.buttons["start"] == "arm"
    assert m.hold_s == 1.5 and m.source == str(f)
    names, sign, scale, dzs, expo = m.arrays("vehicle")
    assert names == ["axis1", "leftx", "righty", "axis3"] and sign.tolist() == [-1, 1, -1, 1]


@pytest.mark.parametrize(
    ("text", "key", "why"),
    [
        ("[joystick]\n", "joystick", "unknown table"),
        ('[vehicle]\nroll = "leftx"\n', "vehicle.roll", "unknown axis"),
        ('[vehicle]\nsurge = "lefty2"\n', "vehicle.surge.axis", "unknown input 'lefty2'"),
        (
            '[vehicle]\nsurge = { axis = "lefty", invert = "yes" }\n',
            "vehicle.surge.invert",
            "true or false",
        ),
        (
            '[vehicle]\nsurge = { axis = "lefty", deadzone = 0.95 }\n',
            "vehicle.surge.deadzone",
            "outside 0.0..0.9",
        ),
        (
            '[vehicle]\nsurge = { axis = "lefty", curve = 2 }\n',
            "vehicle.surge.curve",
            "unknown key",
        ),
        ("[shaping]\nexpo = true\n", "shaping.expo", "expected a number"),
        ('[buttons]\nstart = "launch"\n', "buttons.start", "unknown action 'launch'"),
        ('[buttons]\nbigred = "arm"\n', "buttons.bigred", "unknown button"),
        ('[gripper]\nopen = "trigger"\n', "gripper.open", "unknown input"),
        ("[timing]\nhold_s = 0.01\n", "timing.hold_s", "outside"),
        ("vehicle = 3\n", "vehicle", "expected a table"),
        ("[vehicle\n", "-", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key_and_the_reason(tmp_path, text, key, why):
    f = tmp_path / "m.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_mapping(f)
    assert err.value.key == key and why in err.value.reason, str(err.value)
    assert str(f) in str(err.value)


def test_missing_file_and_empty_path():
    with pytest.raises(ConfigError, match="no such mapping file"):
        load_mapping("/nonexistent/m.toml")
    assert load_mapping("") is DEFAULT_MAPPING


def test_describe_round_trips(tmp_path):
    import tomllib

    text = describe(DEFAULT_MAPPING)
    again = parse_mapping(tomllib.loads(text), "<described>")
    assert again.vehicle == DEFAULT_MAPPING.vehicle and again.arm == DEFAULT_MAPPING.arm
    assert again.buttons == DEFAULT_MAPPING.buttons and again.hold_s == DEFAULT_MAPPING.hold_s
    assert np.array_equal(again.arrays("arm")[1], DEFAULT_MAPPING.arrays("arm")[1])
