"""Gamepads through SDL2 (PySDL2 with the pysdl2-dll binaries) and its game-controller
mappings: Xbox, PlayStation and Logitech F310 pads (SDL's built-in database and HIDAPI
drivers) read as the same named axes and buttons with no set-up. A joystick SDL has no mapping
for is read raw (``axis0``, ``button0``, ``hat0up``) for a mapping file to use, or given an SDL
mapping in a gamecontrollerdb.txt file (``sdl_mappings_file``).

SDL is used from one thread (the service loop's): ``poll`` pumps SDL's events (hot-plug) and
reads the open device's state. SDL's own signal handlers are disabled so SIGINT/SIGTERM reach
the service runtime.
"""

from __future__ import annotations

import ctypes
import logging
import os
import warnings
from typing import Any

from services.teleop.pad import AXES, BUTTONS, DISCONNECTED, PadState

log = logging.getLogger("seapick.teleop.sdl")

_HAT_BITS = (("up", 1), ("right", 2), ("down", 4), ("left", 8))
_STICK_MAX = 32767.0


class SdlUnavailable(RuntimeError):
    """PySDL2 or the SDL2 library is missing, or SDL failed to start."""


def load_sdl() -> Any:
    """The ``sdl2`` module, initialised for game controllers (idempotent: SDL counts inits)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pysdl2-dll announces its binaries
            import sdl2
    except ImportError as exc:
        raise SdlUnavailable(
            f"gamepad input needs PySDL2 and SDL2 (pip install pysdl2 pysdl2-dll): {exc}"
        ) from None
    sdl2.SDL_SetHint(sdl2.SDL_HINT_NO_SIGNAL_HANDLERS, b"1")
    sdl2.SDL_SetHint(sdl2.SDL_HINT_JOYSTICK_ALLOW_BACKGROUND_EVENTS, b"1")
    if sdl2.SDL_Init(sdl2.SDL_INIT_GAMECONTROLLER) != 0:
        raise SdlUnavailable(f"SDL_Init failed: {sdl2.SDL_GetError().decode(errors='replace')}")
    return sdl2


def device_guid(sdl2: Any, index: int) -> str:
    buf = ctypes.create_string_buffer(33)
    sdl2.SDL_JoystickGetGUIDString(sdl2.SDL_JoystickGetDeviceGUID(index), buf, 33)
    return buf.value.decode()


def list_pads() -> list[dict[str, Any]]:
    """Every joystick SDL sees: index, name, GUID, whether SDL maps it as a game controller."""
    sdl2 = load_sdl()
    sdl2.SDL_PumpEvents()
    out = []
    for i in range(sdl2.SDL_NumJoysticks()):
        name = sdl2.SDL_JoystickNameForIndex(i) or b""
        mapping = sdl2.SDL_GameControllerMappingForDeviceIndex(i)
        out.append(
            {
                "index": i,
                "name": name.decode(errors="replace"),
                "guid": device_guid(sdl2, i),
                "game_controller": bool(sdl2.SDL_IsGameController(i)),
                "mapping": (mapping or b"").decode(errors="replace"),
            }
        )
    return out


class SdlInput:
    """The first pad (or the first whose name contains ``select``), hot-plugged."""

    kind = "sdl"

    def __init__(self, select: str = "", mappings_file: str = "", raw: bool = True) -> None:
        self.sdl = sdl2 = load_sdl()
        self.select = select.lower()
        self.raw = raw  # also open joysticks SDL has no game-controller mapping for
        if mappings_file:
            if not os.path.isfile(mappings_file):
                raise SdlUnavailable(f"{mappings_file}: no such SDL mappings file")
            n = sdl2.SDL_GameControllerAddMappingsFromFile(mappings_file.encode())
            if n < 0:
                raise SdlUnavailable(
                    f"{mappings_file}: not an SDL mappings file ({sdl2.SDL_GetError().decode(errors='replace')})"
                )
            log.info("%d SDL mappings from %s", n, mappings_file)
        self._axes = [(n, sdl2.SDL_GameControllerGetAxisFromString(n.encode())) for n in AXES]
        self._buttons = [
            (n, sdl2.SDL_GameControllerGetButtonFromString(n.encode())) for n in BUTTONS
        ]
        self._button_names = {code: n for n, code in self._buttons if code >= 0}
        self._tapped: set[str] = set()  # presses seen in events since the last poll
        self._triggers = {"lefttrigger", "righttrigger"}
        self._event = sdl2.SDL_Event()
        self._gc: Any = None  # SDL_GameController*
        self._js: Any = None  # SDL_Joystick* (also set for a game controller)
        self._instance = -1
        self.name = ""
        self.guid = ""
        self.serial = 0
        self._scan()

    # -- devices -------------------------------------------------------------------------
    def _wanted(self, index: int) -> bool:
        if not self.select:
            return True
        name = (self.sdl.SDL_JoystickNameForIndex(index) or b"").decode(errors="replace")
        return self.select in name.lower() or self.select == device_guid(self.sdl, index)

    def _scan(self) -> None:
        for i in range(self.sdl.SDL_NumJoysticks()):
            if self._js is None:
                self._open(i)

    def _open(self, index: int) -> None:
        sdl2 = self.sdl
        if not self._wanted(index):
            return
        if sdl2.SDL_IsGameController(index):
            gc = sdl2.SDL_GameControllerOpen(index)
            if not gc:
                log.warning(
                    "cannot open pad %d: %s", index, sdl2.SDL_GetError().decode(errors="replace")
                )
                return
            self._gc, self._js = gc, sdl2.SDL_GameControllerGetJoystick(gc)
            name = sdl2.SDL_GameControllerName(gc) or b""
        elif self.raw:
            js = sdl2.SDL_JoystickOpen(index)
            if not js:
                return
            self._gc, self._js = None, js
            name = sdl2.SDL_JoystickName(js) or b""
        else:
            return
        self._instance = sdl2.SDL_JoystickInstanceID(self._js)
        self.name = name.decode(errors="replace")
        self.guid = device_guid(sdl2, index)
        self.serial += 1
        log.warning(
            "pad connected: %s (%s, %s)",
            self.name,
            self.guid,
            "game controller" if self._gc else "raw joystick",
        )

    def _close(self) -> None:
        if self._gc is not None:
            self.sdl.SDL_GameControllerClose(self._gc)
        elif self._js is not None:
            self.sdl.SDL_JoystickClose(self._js)
        if self._js is not None:
            log.warning("pad disconnected: %s", self.name)
        self._gc = self._js = None
        self._instance = -1

    def _attached(self) -> bool:
        if self._gc is not None:
            return bool(self.sdl.SDL_GameControllerGetAttached(self._gc))
        return self._js is not None and bool(self.sdl.SDL_JoystickGetAttached(self._js))

    # -- polling -------------------------------------------------------------------------
    def _pump(self) -> None:
        sdl2, ev = self.sdl, self._event
        while sdl2.SDL_PollEvent(ctypes.byref(ev)):
            t = ev.type
            # a press shorter than a poll still counts: it shows as pressed for one poll
            if t == sdl2.SDL_CONTROLLERBUTTONDOWN and self._gc is not None:
                if ev.cbutton.which == self._instance and ev.cbutton.button in self._button_names:
                    self._tapped.add(self._button_names[ev.cbutton.button])
            elif t == sdl2.SDL_JOYBUTTONDOWN and self._gc is None:
                if ev.jbutton.which == self._instance:
                    self._tapped.add(f"button{ev.jbutton.button}")
            elif t in (sdl2.SDL_CONTROLLERDEVICEREMOVED, sdl2.SDL_JOYDEVICEREMOVED):
                which = (
                    ev.cdevice.which if t == sdl2.SDL_CONTROLLERDEVICEREMOVED else ev.jdevice.which
                )
                if which == self._instance:
                    self._close()
            elif t == sdl2.SDL_JOYDEVICEADDED and self._js is None:
                self._open(ev.jdevice.which)
        if self._js is not None and not self._attached():
            self._close()

    def poll(self, now: float) -> PadState:
        self._pump()
        pressed, self._tapped = self._tapped, set()
        if self._js is None:
            return DISCONNECTED
        sdl2 = self.sdl
        axes: dict[str, float] = {}
        if self._gc is not None:
            gc = self._gc
            for name, code in self._axes:
                value = sdl2.SDL_GameControllerGetAxis(gc, code) / _STICK_MAX
                axes[name] = max(0.0, value) if name in self._triggers else max(-1.0, value)
            for name, code in self._buttons:
                if sdl2.SDL_GameControllerGetButton(gc, code):
                    pressed.add(name)
        else:
            js = self._js
            for i in range(sdl2.SDL_JoystickNumAxes(js)):
                axes[f"axis{i}"] = max(-1.0, sdl2.SDL_JoystickGetAxis(js, i) / _STICK_MAX)
            for i in range(sdl2.SDL_JoystickNumButtons(js)):
                if sdl2.SDL_JoystickGetButton(js, i):
                    pressed.add(f"button{i}")
            for i in range(sdl2.SDL_JoystickNumHats(js)):
                bits = sdl2.SDL_JoystickGetHat(js, i)
                pressed.update(f"hat{i}{d}" for d, bit in _HAT_BITS if bits & bit)
        return PadState(True, self.name, axes, frozenset(pressed), self.serial)

    def close(self) -> None:
        self._close()
        self.sdl.SDL_QuitSubSystem(self.sdl.SDL_INIT_GAMECONTROLLER)
