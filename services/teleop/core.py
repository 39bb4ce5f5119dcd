"""The teleop core: pad state in, what to send out. Pure: every call takes ``now`` (s).

Stale input is never obeyed:
- a pad that is gone gives neutral at once;
- a pad that (re)connects, or a new one, is ignored until every stick it drives has been
  centred for ``recentre_s`` (a pad that reconnects with a stale deflection, Cockpit's issue
  2863, cannot drive the vehicle), and a button or trigger held at connection must be
  released before it acts;
- held actions (arm, disarm, mission abort) fire only after ``hold_s`` of continuous press.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from services.teleop.mapping import ACTIONS, DEFAULT_MAPPING, Mapping, shape
from services.teleop.pad import PadState

Neutral = (0, 0, 500, 0)
Mode = Literal["vehicle", "arm"]


def to_manual(surge: float, sway: float, heave: float, yaw: float) -> tuple[int, int, int, int]:
    """Shaped axes (-1..1) -> MANUAL_CONTROL x, y, z, r (z 0..1000, 500 neutral, up > 500)."""
    clip = np.clip(np.array([surge, sway, heave, yaw]), -1.0, 1.0)
    x, y, r = (int(round(v * 1000.0)) for v in (clip[0], clip[1], clip[3]))
    return x, y, int(round(500.0 + 500.0 * clip[2])), r


class ButtonTracker:
    """Buttons -> actions: press actions on the press, held ones once after ``hold_s``."""

    def __init__(self, buttons: dict[str, str], hold_s: float) -> None:
        self.buttons, self.hold_s = buttons, hold_s
        self._down: dict[str, float] = {}  # button -> since when (now)
        self._fired: set[str] = set()
        self._blocked: set[str] = set()  # held at connection: ignored until released

    def reset(self, pressed: frozenset[str] = frozenset()) -> None:
        self._down.clear()
        self._fired.clear()
        self._blocked = set(pressed)

    def update(self, pressed: frozenset[str], now: float) -> list[str]:
        self._blocked &= pressed
        out: list[str] = []
        for b in list(self._down):
            if b not in pressed:
                del self._down[b]
                self._fired.discard(b)
        for b in pressed:
            action = self.buttons.get(b)
            if action is None or b in self._blocked:
                continue
            if b not in self._down:
                self._down[b] = now
                if not ACTIONS[action]:
                    out.append(action)
                    self._fired.add(b)
            elif b not in self._fired and now - self._down[b] >= self.hold_s:
                out.append(action)
                self._fired.add(b)
        return out


class Edge:
    """A trigger or button used as a switch: True once when it becomes active."""

    def __init__(self, source: str, threshold: float) -> None:
        self.source, self.threshold = source, threshold
        self.active = False
        self.blocked = False

    def _level(self, pad: PadState) -> bool:
        if not self.source:
            return False
        if self.source in pad.buttons:
            return True
        value = pad.axes.get(self.source)
        if value is None:
            return False
        # hysteresis: release at half the threshold
        return value >= (self.threshold / 2 if self.active else self.threshold)

    def reset(self, pad: PadState) -> None:
        self.active = self._level(pad)
        self.blocked = self.active

    def update(self, pad: PadState) -> bool:
        level = self._level(pad)
        rising = level and not self.active
        self.active = level
        if not level:
            self.blocked = False
        return rising and not self.blocked


@dataclass
class Step:
    """What one poll asks for."""

    manual: tuple[int, int, int, int] = Neutral
    arm_velocity_m_s: np.ndarray | None = None  # arm mode: gripper target velocity
    gripper: Literal["open", "close"] | None = None
    actions: list[str] = field(default_factory=list)  # for the service to carry out
    events: list[str] = field(default_factory=list)  # for the operator (HUD, log)


class TeleopCore:
    def __init__(
        self,
        mapping: Mapping = DEFAULT_MAPPING,
        *,
        gain: float = 0.5,
        gain_step: float = 0.1,
        gain_min: float = 0.1,
        gain_max: float = 1.0,
        arm_speed_m_s: float = 0.05,
        recentre_s: float = 0.2,
    ) -> None:
        self.mapping = mapping
        self.gain, self.gain_step = gain, gain_step
        self.gain_min, self.gain_max = gain_min, gain_max
        self.arm_speed_m_s = arm_speed_m_s
        self.recentre_s = recentre_s
        self.mode: Mode = "vehicle"
        self.connected = False
        self.name = ""
        self.recentre_required = True
        self._serial: int | None = None
        self._centred_since: float | None = None
        self.buttons = ButtonTracker(mapping.buttons, mapping.hold_s)
        self.grip_open = Edge(mapping.gripper_open, mapping.trigger_threshold)
        self.grip_close = Edge(mapping.gripper_close, mapping.trigger_threshold)
        self._centre_inputs = sorted(mapping.inputs())
        centre_dz = [a.deadzone for a in (*mapping.vehicle.values(), *mapping.arm.values())]
        self._centre_tol = max(0.05, min(centre_dz, default=0.1))

    # -- connection and staleness --------------------------------------------------------
    def _centred(self, pad: PadState) -> bool:
        return all(abs(pad.axis(a)) <= self._centre_tol for a in self._centre_inputs)

    def _track_connection(self, pad: PadState, now: float, step: Step) -> bool:
        """False while the pad's input must not be obeyed."""
        if not pad.connected:
            if self.connected:
                step.events.append(f"pad disconnected ({self.name}): neutral")
            self.connected, self._serial = False, None
            self.recentre_required, self._centred_since = True, None
            return False
        if pad.serial != self._serial or not self.connected:
            self.connected, self._serial, self.name = True, pad.serial, pad.name
            self.recentre_required, self._centred_since = True, None
            self.buttons.reset(pad.buttons)
            self.grip_open.reset(pad)
            self.grip_close.reset(pad)
            step.events.append(f"pad connected ({pad.name}): centre the sticks to drive")
        if self.recentre_required:
            if not self._centred(pad):
                self._centred_since = None
                return False
            if self._centred_since is None:
                self._centred_since = now
            if now - self._centred_since < self.recentre_s:
                return False
            self.recentre_required = False
            step.events.append("sticks centred: input live")
        return True

    # -- one poll ------------------------------------------------------------------------
    def step(self, pad: PadState, now: float) -> Step:
        step = Step()
        if not self._track_connection(pad, now, step):
            return step
        for action in self.buttons.update(pad.buttons, now):
            self._act(action, step)
        if self.mode == "vehicle":
            names, sign, scale, dz, expo = self.mapping.arrays("vehicle")
            raw = np.array([pad.axis(n) for n in names])
            v = shape(raw * sign, dz, expo) * scale * self.gain
            step.manual = to_manual(*v)
        else:
            names, sign, scale, dz, expo = self.mapping.arrays("arm")
            raw = np.array([pad.axis(n) for n in names])
            step.arm_velocity_m_s = (
                shape(raw * sign, dz, expo) * scale * self.gain * self.arm_speed_m_s
            )
            if self.grip_open.update(pad):
                step.gripper = "open"
            if self.grip_close.update(pad):
                step.gripper = "close"
        return step

    def _act(self, action: str, step: Step) -> None:
        if action == "toggle_mode":
            self.set_mode("arm" if self.mode == "vehicle" else "vehicle")
            step.events.append(f"mode: {self.mode}")
        elif action in ("gain_up", "gain_down"):
            delta = self.gain_step if action == "gain_up" else -self.gain_step
            self.gain = round(min(max(self.gain + delta, self.gain_min), self.gain_max), 3)
            step.events.append(f"gain {self.gain:.0%}")
        step.actions.append(action)

    def set_mode(self, mode: Mode) -> None:
        self.mode = mode
        # switching arms the trigger edges afresh: a trigger held now acts after a release
        for edge in (self.grip_open, self.grip_close):
            edge.active = edge.blocked = True
