"""Gamepads through SDL itself: simulated pads attached with SDL_JoystickAttachVirtualEx are
read by the product's SdlInput through SDL's game-controller layer and hot-plug events."""

from __future__ import annotations

import pytest

from services.teleop.core import TeleopCore
from services.teleop.inputs import FallbackInput
from services.teleop.keyboard import KeyPad
from services.teleop.mapping import parse_mapping
from services.teleop.sdl_input import SdlInput, SdlUnavailable, load_sdl
from services.teleop.virtual_pad import VirtualPad


@pytest.fixture
def pads():
    made: list[VirtualPad] = []

    def make(*args, **kw) -> VirtualPad:
        p = VirtualPad(*args, **kw).attach()
        made.append(p)
        return p

    yield make
    for p in made:
        p.detach()


def test_sdl_knows_xbox_playstation_and_f310_pads_out_of_the_box():
    sdl2 = load_sdl()
    known = {
        "030000005e0400008e02000014010000": "X360",  # Xbox 360 (xpad)
        "030000004c050000cc09000011810000": "PS4",
        "030000004c050000e60c000011810000": "PS5",
        "030000006d0400001dc2000014400000": "F310",  # Logitech F310 in XInput mode
    }
    for guid, name in known.items():
        mapping = sdl2.SDL_GameControllerMappingForGUID(
            sdl2.SDL_JoystickGetGUIDFromString(guid.encode())
        )
        assert mapping and name.encode() in mapping, guid
        assert b"leftx:" in mapping and b"start:" in mapping


def test_a_virtual_game_controller_reads_as_named_axes_and_buttons(pads):
    inp = SdlInput()
    try:
        vp = pads("test pad")
        vp.set_axis("lefty", -1.0)
        vp.set_axis("rightx", 0.5)
        vp.set_axis("righttrigger", 1.0)
        vp.set_button("start", True)
        inp.poll(0.0)  # the hot-plug: SDL opens the pad during this poll
        s = inp.poll(0.004)
        assert s.connected and s.name == "test pad"
        assert s.axes["lefty"] == -1.0 and s.axes["rightx"] == pytest.approx(0.5, abs=1e-4)
        assert s.axes["righttrigger"] == 1.0 and s.axes["lefttrigger"] == 0.0
        assert s.buttons == {"start"}
        vp.detach()
        assert not inp.poll(0.1).connected
        vp.attach()  # comes back with the old state still held
        s2 = inp.poll(0.2)
        assert s2.connected and s2.serial == s.serial + 1 and s2.axes["lefty"] == -1.0
    finally:
        inp.close()


def test_the_pad_named_is_the_one_used(pads):
    pads("first pad")
    second = pads("second pad")
    inp = SdlInput(select="SECOND")
    try:
        second.set_axis("leftx", 1.0)
        s = inp.poll(0.0)
        assert s.name == "second pad" and s.axes["leftx"] == 1.0
    finally:
        inp.close()


def test_a_joystick_sdl_cannot_map_is_read_raw_for_a_mapping_file(pads):
    stick = pads("odd stick", game_controller=False, naxes=4, nbuttons=8, nhats=1)
    inp = SdlInput()
    try:
        stick.set_axis("axis1", -1.0)
        stick.set_button("button7", True)
        stick.set_hat(0, 1)  # up
        s = inp.poll(0.0)
        assert set(s.axes) == {"axis0", "axis1", "axis2", "axis3"} and s.axes["axis1"] == -1.0
        assert s.buttons == {"button7", "hat0up"}
        mapping = parse_mapping(
            {
                "vehicle": {"surge": {"axis": "axis1", "invert": True}},
                "buttons": {"hat0up": "gain_up"},
            },
            "<test>",
        )
        core = TeleopCore(mapping, gain=1.0)
        stick.set_axis("axis1", 0.0)
        stick.set_button("button7", False)
        stick.set_hat(0, 0)
        core.step(inp.poll(0.0), 0.0)
        core.step(inp.poll(0.3), 0.3)
        stick.set_axis("axis1", -1.0)
        assert core.step(inp.poll(0.4), 0.4).manual == (1000, 0, 500, 0)
        stick.set_hat(0, 1)
        assert core.step(inp.poll(0.5), 0.5).actions == ["gain_up"]
    finally:
        inp.close()


def test_an_sdl_mappings_file_makes_a_raw_joystick_a_game_controller(pads, tmp_path):
    stick = pads(
        "odd stick 2",
        game_controller=False,
        naxes=4,
        nbuttons=8,
        nhats=0,
        vendor_id=0x1234,
        product_id=0x5678,
    )
    guid = stick.guid
    db = tmp_path / "gamecontrollerdb.txt"
    db.write_text(
        f"{guid},odd stick 2 mapped,a:b0,b:b1,start:b7,leftx:a0,lefty:a1,rightx:a2,righty:a3,platform:Linux,\n"
    )
    stick.detach()
    inp = SdlInput(mappings_file=str(db))
    try:
        stick.attach()
        stick.set_axis("axis1", -1.0)
        stick.set_button("button7", True)
        s = inp.poll(0.0)
        assert s.axes["lefty"] == -1.0 and s.buttons == {"start"}, s
    finally:
        inp.close()
    with pytest.raises(SdlUnavailable, match="no such SDL mappings file"):
        SdlInput(mappings_file=str(tmp_path / "missing.txt"))


def test_the_keyboard_stands_in_while_no_pad_is_connected(pads):
    class Keys:
        kind = "keyboard"

        def __init__(self) -> None:
            self.pad = KeyPad()

        def poll(self, now):
            return self.pad.state(now)

        def close(self):
            pass

    keys = Keys()
    both = FallbackInput(SdlInput(), keys)
    try:
        keys.pad.feed("w", 0.0)
        s = both.poll(0.0)
        assert both.kind == "keyboard" and s.axes == {"lefty": -1.0}
        vp = pads("late pad")
        s2 = both.poll(0.1)
        assert both.kind == "sdl" and s2.name == "late pad" and s2.serial != s.serial
        vp.detach()
        s3 = both.poll(0.2)
        assert both.kind == "keyboard" and s3.serial not in (s.serial, s2.serial)
    finally:
        both.close()
