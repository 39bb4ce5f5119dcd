"""Input mapping: which stick drives what, with deadzone, expo curve and inversion, and which
button does which action. Pure: no I/O except ``load_mapping`` reading its TOML file.

The default is Blue Robotics Cockpit's default ROV mapping (W3C standard gamepad, which SDL's
game-controller names match): left stick y surge, left stick x sway, right stick x yaw, right
stick y heave; start arms, back disarms, X depth hold, B manual, d-pad up/down gain, shoulders
switch the camera. Cockpit's unused positions carry seapick's own actions: Y toggles
vehicle/arm mode, d-pad left pauses/resumes the mission, d-pad right (held) aborts it; in arm
mode the triggers open/close the gripper.

A mapping file (TOML) overrides any part::

    [shaping]                     # defaults for every axis below
    deadzone = 0.1                # |input| below this is 0; the rest is rescaled to 0..1
    expo = 0.3                    # 0 linear .. 1 cubic: finer control near the centre

    [vehicle]                     # surge, sway, heave, yaw
    surge = { axis = "lefty", invert = true }
    heave = { axis = "axis3", invert = true, deadzone = 0.15, expo = 0.0 }

    [arm]                         # x (forward), y (port), z (up) of the gripper target
    x = { axis = "lefty", invert = true }

    [gripper]
    open = "lefttrigger"          # an axis (pressed past threshold) or a button
    close = "righttrigger"
    threshold = 0.5

    [buttons]                     # button -> action (see ACTIONS)
    start = "arm"
    a = "none"                    # unassign a default

    [timing]
    hold_s = 1.0                  # how long arm, disarm and mission_abort must be held
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from services.teleop.pad import AXES, BUTTONS
from shared.config import ConfigError

VEHICLE_AXES = ("surge", "sway", "heave", "yaw")
ARM_AXES = ("x", "y", "z")
# action -> held (True: fires once held for hold_s; False: fires on press)
ACTIONS: dict[str, bool] = {
    "arm": True,
    "disarm": True,
    "toggle_mode": False,
    "depth_hold": False,
    "manual": False,
    "gain_up": False,
    "gain_down": False,
    "camera_next": False,
    "camera_prev": False,
    "mission_pause": False,
    "mission_abort": True,
    "take_lease": True,
    "none": False,
}
_RAW = ("axis", "button", "hat")


@dataclass(frozen=True)
class AxisMap:
    """One output axis from one input axis."""

    axis: str
    invert: bool = False
    deadzone: float = 0.1
    expo: float = 0.0
    scale: float = 1.0


@dataclass(frozen=True)
class Mapping:
    vehicle: dict[str, AxisMap]
    arm: dict[str, AxisMap]
    buttons: dict[str, str]
    gripper_open: str = "lefttrigger"
    gripper_close: str = "righttrigger"
    trigger_threshold: float = 0.5
    hold_s: float = 1.0
    source: str = "<default>"
    _arrays: dict[str, tuple[np.ndarray, ...]] = field(default_factory=dict, compare=False)

    def arrays(
        self, group: str
    ) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Input names and per-axis sign, scale, deadzone, expo of a group, for ``shape``."""
        axes = self.vehicle if group == "vehicle" else self.arm
        names = [a.axis for a in axes.values()]
        cached = self._arrays.get(group)
        if cached is None:
            cached = (
                np.array([-1.0 if a.invert else 1.0 for a in axes.values()]),
                np.array([a.scale for a in axes.values()]),
                np.array([a.deadzone for a in axes.values()]),
                np.array([a.expo for a in axes.values()]),
            )
            self._arrays[group] = cached
        return (names, *cached)

    def inputs(self) -> set[str]:
        """Every input axis the mapping reads (all must be centred after a reconnect)."""
        return {a.axis for a in (*self.vehicle.values(), *self.arm.values())}


def shape(values: Any, deadzone: Any = 0.1, expo: Any = 0.0) -> np.ndarray:
    """Deadzone then expo, elementwise, on inputs in -1..1 (clipped); 0 stays 0, +-1 stays +-1.

    Outside the deadzone the magnitude is rescaled to start at 0, so there is no jump at its
    edge; expo blends linear and cubic: ``(1 - e) u + e u**3``.
    """
    v = np.clip(np.asarray(values, float), -1.0, 1.0)
    dz = np.asarray(deadzone, float)
    e = np.asarray(expo, float)
    mag = np.clip((np.abs(v) - dz) / (1.0 - dz), 0.0, 1.0)
    mag = (1.0 - e) * mag + e * mag**3
    return np.sign(v) * mag


def _default() -> Mapping:
    stick = {"deadzone": 0.1, "expo": 0.3}
    return Mapping(
        vehicle={
            "surge": AxisMap("lefty", invert=True, **stick),
            "sway": AxisMap("leftx", **stick),
            "heave": AxisMap("righty", invert=True, **stick),
            "yaw": AxisMap("rightx", **stick),
        },
        # arm_mount: x forward, y to port, z up; SDL's stick y is down, x is right
        arm={
            "x": AxisMap("lefty", invert=True, **stick),
            "y": AxisMap("leftx", invert=True, **stick),
            "z": AxisMap("righty", invert=True, **stick),
        },
        buttons={
            "start": "arm",
            "back": "disarm",
            "x": "depth_hold",
            "b": "manual",
            "y": "toggle_mode",
            "dpup": "gain_up",
            "dpdown": "gain_down",
            "leftshoulder": "camera_prev",
            "rightshoulder": "camera_next",
            "dpleft": "mission_pause",
            "dpright": "mission_abort",
            "guide": "take_lease",
        },
    )


DEFAULT_MAPPING = _default()


def _is_input(name: str, kinds: tuple[str, ...]) -> bool:
    if ("axis" in kinds and name in AXES) or ("button" in kinds and name in BUTTONS):
        return True
    for raw in kinds:
        if name.startswith(raw):
            rest = name[len(raw) :]
            if raw == "hat":
                return (
                    len(rest) > 1
                    and rest[0].isdigit()
                    and rest[1:] in ("up", "down", "left", "right")
                )
            return rest.isdigit()
    return False


def _number(value: Any, src: str, key: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(src, key, f"expected a number, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(src, key, f"{value} is outside {lo}..{hi}")
    return float(value)


def _table(data: dict[str, Any], name: str, src: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise ConfigError(src, name, "expected a table")
    return value


def _axis(value: Any, src: str, key: str, shaping: dict[str, float], base: AxisMap) -> AxisMap:
    if isinstance(value, str):
        value = {"axis": value}
    if not isinstance(value, dict):
        raise ConfigError(src, key, f"expected an axis name or a table, got {value!r}")
    unknown = set(value) - {"axis", "invert", "deadzone", "expo", "scale"}
    if unknown:
        raise ConfigError(
            src, f"{key}.{sorted(unknown)[0]}", "unknown key (axis, invert, deadzone, expo, scale)"
        )
    axis = value.get("axis", base.axis)
    if not isinstance(axis, str) or not _is_input(axis, ("axis",) + _RAW):
        raise ConfigError(
            src,
            f"{key}.axis",
            f"unknown input {axis!r} (an SDL axis {', '.join(AXES)}, or axisN/buttonN/hatNup)",
        )
    invert = value.get("invert", base.invert)
    if not isinstance(invert, bool):
        raise ConfigError(src, f"{key}.invert", f"expected true or false, got {invert!r}")
    return AxisMap(
        axis=axis,
        invert=invert,
        deadzone=_number(
            value.get("deadzone", shaping.get("deadzone", base.deadzone)),
            src,
            f"{key}.deadzone",
            0.0,
            0.9,
        ),
        expo=_number(
            value.get("expo", shaping.get("expo", base.expo)), src, f"{key}.expo", 0.0, 1.0
        ),
        scale=_number(value.get("scale", base.scale), src, f"{key}.scale", 0.0, 1.0),
    )


def parse_mapping(data: dict[str, Any], src: str, base: Mapping = DEFAULT_MAPPING) -> Mapping:
    """A mapping from a TOML document's tables, over ``base``; errors name the key and reason."""
    unknown = set(data) - {"shaping", "vehicle", "arm", "gripper", "buttons", "timing"}
    if unknown:
        raise ConfigError(
            src,
            sorted(unknown)[0],
            "unknown table (shaping, vehicle, arm, gripper, buttons, timing)",
        )
    shaping = _table(data, "shaping", src)
    for key in shaping:
        if key not in ("deadzone", "expo"):
            raise ConfigError(src, f"shaping.{key}", "unknown key (deadzone, expo)")
    limits = {"deadzone": (0.0, 0.9), "expo": (0.0, 1.0)}
    shaping = {k: _number(v, src, f"shaping.{k}", *limits[k]) for k, v in shaping.items()}
    groups: dict[str, dict[str, AxisMap]] = {}
    for group, names, axes in (
        ("vehicle", VEHICLE_AXES, base.vehicle),
        ("arm", ARM_AXES, base.arm),
    ):
        table = _table(data, group, src)
        for key in table:
            if key not in names:
                raise ConfigError(
                    src, f"{group}.{key}", f"unknown axis (expected {', '.join(names)})"
                )
        groups[group] = {
            n: _axis(table.get(n, {}), src, f"{group}.{n}", shaping, axes[n]) for n in names
        }
    buttons = dict(base.buttons)
    for button, action in _table(data, "buttons", src).items():
        if not _is_input(button, ("button", "hat")):
            raise ConfigError(
                src,
                f"buttons.{button}",
                f"unknown button (SDL names: {', '.join(BUTTONS)}; or buttonN, hatNup)",
            )
        if action not in ACTIONS:
            raise ConfigError(
                src, f"buttons.{button}", f"unknown action {action!r} (one of {', '.join(ACTIONS)})"
            )
        buttons[button] = action
    buttons = {b: a for b, a in buttons.items() if a != "none"}
    gripper = _table(data, "gripper", src)
    for key in gripper:
        if key not in ("open", "close", "threshold"):
            raise ConfigError(src, f"gripper.{key}", "unknown key (open, close, threshold)")
    g_open, g_close = (
        gripper.get("open", base.gripper_open),
        gripper.get("close", base.gripper_close),
    )
    for key, name in (("open", g_open), ("close", g_close)):
        if not isinstance(name, str) or not (
            name == "" or _is_input(name, ("axis", "button") + _RAW)
        ):
            raise ConfigError(src, f"gripper.{key}", f"unknown input {name!r}")
    timing = _table(data, "timing", src)
    for key in timing:
        if key != "hold_s":
            raise ConfigError(src, f"timing.{key}", "unknown key (hold_s)")
    return replace(
        base,
        vehicle=groups["vehicle"],
        arm=groups["arm"],
        buttons=buttons,
        gripper_open=g_open,
        gripper_close=g_close,
        trigger_threshold=_number(
            gripper.get("threshold", base.trigger_threshold), src, "gripper.threshold", 0.05, 0.95
        ),
        hold_s=_number(timing.get("hold_s", base.hold_s), src, "timing.hold_s", 0.2, 5.0),
        source=src,
        _arrays={},
    )


def load_mapping(path: str | Path | None) -> Mapping:
    """The mapping of a TOML file over the default (the default for an empty path)."""
    if not path:
        return DEFAULT_MAPPING
    src = str(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(src, "-", "no such mapping file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(src, "-", f"cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(src, "-", f"not valid TOML: {exc}") from None
    return parse_mapping(data, src)


def describe(mapping: Mapping) -> str:
    """The mapping as TOML (``seapick teleop mapping`` prints it; a starting point for a file)."""
    lines = [f"# seapick teleop mapping ({mapping.source})", ""]
    for group, axes in (("vehicle", mapping.vehicle), ("arm", mapping.arm)):
        lines.append(f"[{group}]")
        for name, a in axes.items():
            lines.append(
                f'{name} = {{ axis = "{a.axis}", invert = {str(a.invert).lower()}, '
                f"deadzone = {a.deadzone:g}, expo = {a.expo:g}, scale = {a.scale:g} }}"
            )
        lines.append("")
    lines += [
        "[gripper]",
        f'open = "{mapping.gripper_open}"',
        f'close = "{mapping.gripper_close}"',
        f"threshold = {mapping.trigger_threshold:g}",
        "",
        "[buttons]",
        *(f'{b} = "{a}"' for b, a in mapping.buttons.items()),
        "",
        "[timing]",
        f"hold_s = {mapping.hold_s:g}",
    ]
    return "\n".join(lines) + "\n"
