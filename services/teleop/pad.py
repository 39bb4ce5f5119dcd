"""What every input device gives the teleop core: one ``PadState`` per poll.

Axis and button names are SDL's game-controller names (``leftx`` ... ``righttrigger``, ``a``
... ``dpright``), so a mapping means the same on an Xbox, PlayStation or Logitech F310 pad.
A joystick SDL has no mapping for reports raw names (``axis0``, ``button3``, ``hat0up``),
which a mapping file can use. Sticks are in -1..1 (SDL's convention: +y is down), triggers in
0..1.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

STICK_AXES = ("leftx", "lefty", "rightx", "righty")
TRIGGER_AXES = ("lefttrigger", "righttrigger")
AXES = STICK_AXES + TRIGGER_AXES
BUTTONS = (
    "a",
    "b",
    "x",
    "y",
    "back",
    "guide",
    "start",
    "leftstick",
    "rightstick",
    "leftshoulder",
    "rightshoulder",
    "dpup",
    "dpdown",
    "dpleft",
    "dpright",
    "misc1",
    "paddle1",
    "paddle2",
    "paddle3",
    "paddle4",
    "touchpad",
)


@dataclass(frozen=True)
class PadState:
    """One poll of an input device.

    ``serial`` changes on every (re)connection: the core treats a new serial as a new device
    whose sticks must be centred before they are obeyed.
    """

    connected: bool
    name: str = ""
    axes: Mapping[str, float] = field(default_factory=dict)
    buttons: frozenset[str] = frozenset()
    serial: int = 0

    def axis(self, name: str) -> float:
        return float(self.axes.get(name, 0.0))


DISCONNECTED = PadState(connected=False)


class InputSource(Protocol):
    """An input device behind the teleop core (SDL game controller, terminal keyboard)."""

    kind: str  # "sdl", "keyboard" or "none"

    def poll(self, now: float) -> PadState: ...

    def close(self) -> None: ...


class NoInput:
    """No input device: the station shows the page and can hold the lease, sending neutral."""

    kind = "none"

    def poll(self, now: float) -> PadState:
        return DISCONNECTED

    def close(self) -> None:
        pass
