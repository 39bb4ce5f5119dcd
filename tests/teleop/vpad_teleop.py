"""A test component: the real teleop service with a simulated gamepad attached inside SDL.

SDL's virtual joysticks live in the process that reads them, so this component attaches a
``VirtualPad`` in the teleop process and lets the test drive it over the bus
(``test/vpad/<station>``: set axes/buttons, unplug, replug). Everything after the pad — SDL's
game-controller layer, hot-plug events, the teleop core, the lease, the page — is the product.
"""

from __future__ import annotations

import time
from typing import Literal

from services.teleop import PARAMS as TELEOP_PARAMS
from services.teleop.service import run as run_teleop
from services.teleop.virtual_pad import VirtualPad
from shared.config import Params, param
from shared.messages import Accepted, Message
from shared.runtime import Component
from shared.topics import Topic


class VPadCommand(Message, forbid_unknown_fields=True):
    __schema__ = "seapick_test.VPadCommand"
    action: Literal["set", "unplug", "replug", "centre"] = "set"
    axes: dict[str, float] = {}
    buttons: dict[str, bool] = {}


VPAD = Topic("test/vpad/{station}", VPadCommand, kind="command", qos="command", reply=Accepted)

PARAMS = Params(
    (
        *TELEOP_PARAMS.items,
        param("attach", bool, True, help="attach the virtual pad at start"),
        param("pad_name", str, "seapick virtual pad"),
    )
)


async def run(config, bus, clock, health) -> None:
    pad = VirtualPad(config.pad_name)
    if config.attach:
        pad.attach()

    def on_command(cmd: VPadCommand) -> Accepted:
        if cmd.action == "unplug":
            pad.detach()
        elif cmd.action == "replug":
            pad.attach()
        elif cmd.action == "centre":
            pad.centre()
        for name, value in cmd.axes.items():
            pad.set_axis(name, value)
        for name, down in cmd.buttons.items():
            pad.set_button(name, down)
        return Accepted(detail=f"{time.monotonic():.6f}")

    teleop = {k: v for k, v in config.items() if k in TELEOP_PARAMS.by_name}
    teleop["input"] = "sdl"
    bus.serve(VPAD, on_command, station=config.station)
    try:
        await run_teleop(type(config)(teleop), bus, clock, health)
    finally:
        pad.detach()


COMPONENT = Component("vpad_teleop", PARAMS, "tests.teleop.vpad_teleop:run", sim_time=False)
