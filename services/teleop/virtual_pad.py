"""A simulated gamepad inside SDL itself (SDL_JoystickAttachVirtualEx), for tests, benchmarks
and demos: the teleop input reads it exactly like a real pad, through SDL's game-controller
layer and hot-plug events. It lives in the process that reads it (SDL's virtual devices are
per process); call it from the thread that polls SDL.
"""

from __future__ import annotations

import ctypes
from typing import Any

from services.teleop.pad import AXES, BUTTONS, TRIGGER_AXES
from services.teleop.sdl_input import device_guid, load_sdl

_STICK_MAX = 32767


class VirtualPad:
    """A virtual game controller with SDL's standard axes and buttons.

    ``game_controller=False`` attaches a plain joystick (``naxes``/``nbuttons``/``nhats``) that
    SDL has no mapping for, as an unknown USB stick would be.
    """

    def __init__(
        self,
        name: str = "seapick virtual pad",
        *,
        game_controller: bool = True,
        naxes: int = 6,
        nbuttons: int = 16,
        nhats: int = 1,
        vendor_id: int = 0,
        product_id: int = 0,
    ) -> None:
        self.sdl = load_sdl()
        self.name = name
        self.game_controller = game_controller
        self._shape = (naxes, nbuttons, nhats, vendor_id, product_id)
        self._name_buf = name.encode()
        self.index: int | None = None
        self._js: Any = None
        self.axes: dict[str, float] = {}
        self.buttons: dict[str, bool] = {}

    def attach(self) -> VirtualPad:
        sdl2 = self.sdl
        naxes, nbuttons, nhats, vendor, product = self._shape
        desc = sdl2.SDL_VirtualJoystickDesc()
        desc.version = sdl2.SDL_VIRTUAL_JOYSTICK_DESC_VERSION
        if self.game_controller:
            desc.type = sdl2.SDL_JOYSTICK_TYPE_GAMECONTROLLER
            desc.naxes = sdl2.SDL_CONTROLLER_AXIS_MAX
            desc.nbuttons = sdl2.SDL_CONTROLLER_BUTTON_MAX
        else:
            desc.type = sdl2.SDL_JOYSTICK_TYPE_UNKNOWN
            desc.naxes, desc.nbuttons, desc.nhats = naxes, nbuttons, nhats
        desc.vendor_id, desc.product_id = vendor, product
        desc.name = self._name_buf
        index = sdl2.SDL_JoystickAttachVirtualEx(ctypes.byref(desc))
        if index < 0:
            raise RuntimeError(f"SDL_JoystickAttachVirtualEx: {sdl2.SDL_GetError().decode()}")
        self.index = index
        self._js = sdl2.SDL_JoystickOpen(index)  # our handle to set its values
        if self.game_controller:
            for name in TRIGGER_AXES:
                self._set_axis(name, self.axes.get(name, 0.0))
        for name, value in self.axes.items():  # a replug keeps the last (maybe stale) state
            self._set_axis(name, value)
        for name, down in self.buttons.items():
            self._set_button(name, down)
        return self

    @property
    def attached(self) -> bool:
        return self._js is not None

    def _device_index(self) -> int | None:
        if self._js is None:
            return None
        sdl2 = self.sdl
        instance = sdl2.SDL_JoystickInstanceID(self._js)
        for i in range(sdl2.SDL_NumJoysticks()):
            if sdl2.SDL_JoystickGetDeviceInstanceID(i) == instance:
                return i
        return None

    @property
    def guid(self) -> str:
        """SDL's GUID of this device (what a gamecontrollerdb.txt line starts with)."""
        index = self._device_index()
        if index is None:
            raise RuntimeError("the virtual pad is not attached")
        return device_guid(self.sdl, index)

    def detach(self) -> None:
        if self._js is None:
            return
        index = self._device_index()
        self.sdl.SDL_JoystickClose(self._js)
        self._js = None
        if index is not None:
            self.sdl.SDL_JoystickDetachVirtual(index)

    def _axis_code(self, name: str) -> int:
        if self.game_controller:
            if name not in AXES:
                raise ValueError(f"unknown axis {name!r} (one of {', '.join(AXES)})")
            return self.sdl.SDL_GameControllerGetAxisFromString(name.encode())
        if not name.startswith("axis") or not name[4:].isdigit():
            raise ValueError(f"a raw joystick has axes axis0..axisN, not {name!r}")
        return int(name[4:])

    def _button_code(self, name: str) -> int:
        if self.game_controller:
            if name not in BUTTONS:
                raise ValueError(f"unknown button {name!r} (one of {', '.join(BUTTONS)})")
            return self.sdl.SDL_GameControllerGetButtonFromString(name.encode())
        if not name.startswith("button") or not name[6:].isdigit():
            raise ValueError(f"a raw joystick has buttons button0..buttonN, not {name!r}")
        return int(name[6:])

    def _set_axis(self, name: str, value: float) -> None:
        if self._js is None:
            return
        if self.game_controller and name in TRIGGER_AXES:
            # SDL maps a virtual trigger's whole axis range onto 0..1: rest is -32768
            raw = int(round(-32768 + max(0.0, min(1.0, value)) * 65535))
        else:
            raw = int(round(max(-1.0, min(1.0, value)) * _STICK_MAX))
        self.sdl.SDL_JoystickSetVirtualAxis(self._js, self._axis_code(name), raw)

    def _set_button(self, name: str, down: bool) -> None:
        if self._js is not None:
            self.sdl.SDL_JoystickSetVirtualButton(self._js, self._button_code(name), int(down))

    def set_axis(self, name: str, value: float) -> None:
        """A stick in -1..1 (SDL's convention: +y down) or a trigger in 0..1."""
        self._axis_code(name)
        self.axes[name] = float(value)
        self._set_axis(name, value)

    def set_button(self, name: str, down: bool) -> None:
        self._button_code(name)
        self.buttons[name] = bool(down)
        self._set_button(name, down)

    def set_hat(self, hat: int, bits: int) -> None:
        if self._js is not None:
            self.sdl.SDL_JoystickSetVirtualHat(self._js, hat, bits)

    def centre(self) -> None:
        for name in list(self.axes):
            self.set_axis(name, 0.0)
        for name in list(self.buttons):
            self.set_button(name, False)
