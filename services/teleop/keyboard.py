"""Keyboard fallback in a terminal, for when no gamepad is present.

The keys make a pad (``KeyPad``): each key presses an SDL axis or button name, so the same
mapping and core drive the vehicle. A terminal reports presses, never releases: a key counts
as held while its auto-repeat keeps coming. The first press lasts ``first_hold_s`` (it covers
the terminal's repeat delay, so a tap is a short nudge); each repeat extends it by only
``repeat_hold_s``, so letting go stops within that. Space stops everything at once. Held
actions (arm, disarm, abort) need the key held down for the mapping's ``hold_s``.
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import termios
import tty

from services.teleop.pad import AXES, PadState

# key -> (input, value): an axis value, or a button (value 1)
KEYS: dict[str, tuple[str, float]] = {
    "w": ("lefty", -1.0),  # surge forward (SDL: stick up is -y)
    "s": ("lefty", 1.0),
    "a": ("leftx", -1.0),  # sway left
    "d": ("leftx", 1.0),
    "q": ("rightx", -1.0),  # yaw left
    "e": ("rightx", 1.0),
    "r": ("righty", -1.0),  # up
    "f": ("righty", 1.0),  # down
    "UP": ("lefty", -1.0),
    "DOWN": ("lefty", 1.0),
    "LEFT": ("rightx", -1.0),
    "RIGHT": ("rightx", 1.0),
    "o": ("lefttrigger", 1.0),  # arm mode: open the gripper
    "l": ("righttrigger", 1.0),  # arm mode: close it
    "m": ("y", 1.0),  # vehicle/arm mode
    "h": ("x", 1.0),  # depth hold
    "n": ("b", 1.0),  # manual
    "+": ("dpup", 1.0),  # gain up
    "=": ("dpup", 1.0),
    "-": ("dpdown", 1.0),
    "[": ("leftshoulder", 1.0),  # camera
    "]": ("rightshoulder", 1.0),
    "p": ("dpleft", 1.0),  # mission pause / resume
    "K": ("dpright", 1.0),  # mission abort (hold)
    "A": ("start", 1.0),  # arm (hold)
    "Z": ("back", 1.0),  # disarm (hold)
    "T": ("guide", 1.0),  # take the control lease (hold)
}
_ARROWS = {"A": "UP", "B": "DOWN", "C": "RIGHT", "D": "LEFT"}
STOP_KEY = " "
HELP = (
    "keyboard teleop: w/s surge, a/d sway, q/e yaw, r/f up/down (or arrows), space stops;\n"
    "  m vehicle/arm mode, o/l gripper open/close, h depth hold, n manual, +/- gain,\n"
    "  [ ] camera, p pause, hold K abort, hold A arm, hold Z disarm, hold T take control; Ctrl-C quits"
)


def parse_keys(data: str) -> list[str]:
    """Key names in typed text: characters, and UP/DOWN/LEFT/RIGHT for arrow sequences."""
    out: list[str] = []
    i = 0
    while i < len(data):
        if data.startswith("\x1b[", i) and i + 2 < len(data) and data[i + 2] in _ARROWS:
            out.append(_ARROWS[data[i + 2]])
            i += 3
            continue
        out.append(data[i])
        i += 1
    return out


class KeyPad:
    """Typed keys -> a ``PadState`` (pure: the caller feeds text and the time)."""

    def __init__(
        self, first_hold_s: float = 0.6, repeat_hold_s: float = 0.15, name: str = "keyboard"
    ) -> None:
        self.first_hold_s, self.repeat_hold_s = first_hold_s, repeat_hold_s
        self.name = name
        self._until: dict[str, float] = {}  # key -> held until

    def feed(self, text: str, now: float) -> None:
        for key in parse_keys(text):
            if key == STOP_KEY:
                self._until.clear()
            elif key in KEYS:
                held = self._until.get(key, -1.0) >= now
                self._until[key] = now + (self.repeat_hold_s if held else self.first_hold_s)

    def state(self, now: float) -> PadState:
        self._until = {k: t for k, t in self._until.items() if t >= now}
        axes: dict[str, float] = {}
        buttons: set[str] = set()
        for key in self._until:
            name, value = KEYS[key]
            if name in AXES:
                axes[name] = value
            else:
                buttons.add(name)
        return PadState(True, self.name, axes, frozenset(buttons), serial=1)


class TerminalKeyboard:
    """``KeyPad`` fed from a terminal (stdin in cbreak mode: Ctrl-C still interrupts)."""

    kind = "keyboard"

    def __init__(self, fd: int | None = None, **kw: float) -> None:
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise RuntimeError("keyboard input needs a terminal (stdin is not a tty)")
        self.pad = KeyPad(**kw)
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        print(HELP, file=sys.stderr, flush=True)

    def poll(self, now: float) -> PadState:
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 256)
            if not data:
                break
            self.pad.feed(data.decode(errors="ignore"), now)
        return self.pad.state(now)

    def close(self) -> None:
        with contextlib.suppress(termios.error):
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
