"""Choosing the input device from the config: an SDL pad, the terminal keyboard, or both (the
keyboard while no pad is connected)."""

from __future__ import annotations

import logging
import os
import sys
from typing import Any

from services.teleop.pad import InputSource, NoInput, PadState

log = logging.getLogger("seapick.teleop")


class FallbackInput:
    """The primary device while it is connected, else the fallback. Switching counts as a new
    device (a new serial), so the sticks must be centred again."""

    def __init__(self, primary: InputSource, fallback: InputSource) -> None:
        self.primary, self.fallback = primary, fallback
        self.kind = primary.kind
        self._active: InputSource | None = None
        self._serial = 0
        self._inner: tuple[int, int] = (-1, -1)

    def poll(self, now: float) -> PadState:
        state = self.primary.poll(now)
        source = self.primary
        if not state.connected:
            state, source = self.fallback.poll(now), self.fallback
        key = (id(source), state.serial)
        if key != self._inner or source is not self._active:
            self._serial += 1
            self._inner, self._active = key, source
        self.kind = source.kind
        return PadState(state.connected, state.name, state.axes, state.buttons, self._serial)

    def close(self) -> None:
        self.primary.close()
        self.fallback.close()


def make_input(config: Any) -> InputSource:
    """The input of ``config.input``; raises with the reason when it cannot be had."""
    kind = config.input
    if kind == "none":
        return NoInput()
    if kind == "keyboard":
        from services.teleop.keyboard import TerminalKeyboard

        return TerminalKeyboard()
    from services.teleop.sdl_input import SdlInput, SdlUnavailable

    if kind == "sdl":
        return SdlInput(config.pad, config.sdl_mappings_file)
    try:
        tty = sys.stdin is not None and os.isatty(sys.stdin.fileno())
    except (ValueError, OSError):  # stdin closed or not a file
        tty = False
    try:
        pad: InputSource = SdlInput(config.pad, config.sdl_mappings_file)
    except SdlUnavailable as exc:
        log.warning("no gamepad input: %s", exc)
        pad = NoInput()
    if not tty:
        return pad
    from services.teleop.keyboard import TerminalKeyboard

    return FallbackInput(pad, TerminalKeyboard())
