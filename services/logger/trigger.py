"""When a dive starts and stops (pure: fed observations, returns decisions).

A dive is one file set. Triggers:

- ``always``: one dive per logger run (starts at once, ends when the logger stops);
- ``armed``: while ``vehicle/telemetry`` says ``armed``;
- ``mission``: while the sequencer's state is not idle (``sequencer/state`` field ``state``);
- ``field``: while a configured field of a configured key is active;
- ``command``: only ``logger/dive`` start/stop requests.

``logger/dive`` start/stop work with every trigger (a manual start holds until a manual stop).
The dive ends only after the condition has been inactive for ``stop_delay_s``, so a brief
disarm or a mission restart does not cut the dive in two.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

NS = 1_000_000_000
TriggerMode = Literal["always", "armed", "mission", "field", "command"]
Decision = Literal["start", "stop"] | None

# (relative key, field, values meaning "not diving"; empty: falsy means not diving)
PRESETS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "armed": ("vehicle/telemetry", "armed", ()),
    "mission": ("sequencer/state", "state", ("idle", "done", "aborted", "failed")),
}


@dataclass(frozen=True)
class TriggerRule:
    """Which field of which key says a dive is on."""

    key: str  # relative to seapick/<vehicle>/ (or a full key starting with "seapick/")
    field: str  # dotted path into the JSON message
    idle_values: tuple[str, ...] = ()

    def active(self, message: Any) -> bool | None:
        """Whether the message says "diving"; None when it does not have the field."""
        value: Any = message
        for part in self.field.split("."):
            if not isinstance(value, dict) or part not in value:
                return None
            value = value[part]
        if self.idle_values:
            return str(value) not in self.idle_values
        return bool(value)


def make_rule(
    mode: TriggerMode, key: str = "", field: str = "", idle_values: Sequence[str] = ()
) -> TriggerRule | None:
    """The rule for a mode; ``key``/``field``/``idle_values`` override a preset's."""
    if mode in ("always", "command"):
        return None
    preset_key, preset_field, preset_idle = PRESETS.get(mode, ("", "", ()))
    rule = TriggerRule(key or preset_key, field or preset_field, tuple(idle_values) or preset_idle)
    if not rule.key or not rule.field:
        raise ValueError(f"trigger {mode!r} needs trigger_key and trigger_field")
    return rule


class DiveTrigger:
    """Decides dive start/stop from observations; ``recording`` is the current decision."""

    def __init__(self, mode: TriggerMode, stop_delay_s: float = 10.0) -> None:
        self.mode = mode
        self.stop_delay_ns = int(stop_delay_s * NS)
        self.recording = False
        self._manual = False  # a logger/dive start holds the dive until a stop
        self._inactive_since: int | None = None
        self._held_off = False  # stopped by hand while active: wait for inactive first

    def begin(self, now_ns: int) -> Decision:
        """At logger start: ``always`` starts a dive at once."""
        if self.mode == "always":
            return self._start()
        return None

    def observe(self, active: bool | None, now_ns: int) -> Decision:
        """A trigger message said diving (True) or not (False); None is ignored."""
        if active is None or self.mode in ("always", "command"):
            return None
        if active:
            self._inactive_since = None
            return None if self.recording or self._held_off else self._start()
        self._held_off = False
        if self._inactive_since is None:
            self._inactive_since = now_ns
        return self.tick(now_ns)

    def tick(self, now_ns: int) -> Decision:
        """Time passes: end the dive once the condition has been off for stop_delay_s."""
        if not self.recording or self._manual or self._inactive_since is None:
            return None
        if self.mode in ("always", "command"):
            return None
        if now_ns - self._inactive_since >= self.stop_delay_ns:
            return self._stop()
        return None

    def command(self, action: str) -> Decision:
        """A ``logger/dive`` start or stop."""
        if action == "start":
            self._manual = True
            return None if self.recording else self._start()
        if action == "stop":
            self._manual = False
            self._inactive_since = None
            self._held_off = self.mode not in ("always", "command")
            return self._stop() if self.recording else None
        raise ValueError(f"unknown dive action {action!r} (start, stop)")

    def _start(self) -> Decision:
        self.recording = True
        self._inactive_since = None
        return "start"

    def _stop(self) -> Decision:
        self.recording = False
        self._inactive_since = None
        return "stop"
