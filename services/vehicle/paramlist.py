"""All the autopilot's parameters, read at connect as a GCS does: PARAM_REQUEST_LIST, then the
indices that did not come asked one by one (PARAM_REQUEST_READ by index) when the stream stalls.
Pure: the service sends what ``due`` returns and publishes ``take_result`` once."""

from __future__ import annotations

from dataclasses import dataclass, field

STALL_S = 1.5  # no PARAM_VALUE this long while some are missing: ask for the missing ones
RETRIES = 3  # rounds of asking for missing indices before publishing what came
BATCH = 40  # missing indices asked per round (a serial link must not be flooded)
NO_INDEX = 65535  # PARAM_VALUE answering a read by name or a set carries no index


@dataclass
class ParamList:
    values: dict[str, float] = field(default_factory=dict)
    count: int | None = None  # param_count as the autopilot reports it
    active: bool = False
    _indices: set[int] = field(default_factory=set)
    _last_value: float = 0.0
    _rounds: int = 0
    _list_due: bool = False
    _result: tuple[dict[str, float], int, bool] | None = None

    def start(self, now: float) -> None:
        """Read everything afresh (connect, reboot)."""
        self.values, self.count, self._indices = {}, None, set()
        self.active, self._list_due, self._rounds = True, True, 0
        self._last_value = now
        self._result = None

    def on_value(self, name: str, value: float, index: int, count: int, now: float) -> None:
        if name:
            self.values[name] = value
        if not self.active or index == NO_INDEX or index < 0:
            return
        self.count = count
        self._indices.add(index)
        self._last_value = now
        if len(self._indices) >= count:
            self._finish(True)

    def due(self, now: float) -> tuple[bool, list[int]]:
        """(send PARAM_REQUEST_LIST now, indices to read one by one now)."""
        if not self.active:
            return False, []
        if self._list_due:
            self._list_due = False
            return True, []
        if now - self._last_value < STALL_S:
            return False, []
        if self.count is None or self._rounds >= RETRIES:
            if self.count is None and self._rounds < RETRIES:  # nothing came: ask again
                self._rounds += 1
                self._last_value = now
                return True, []
            self._finish(False)
            return False, []
        self._rounds += 1
        self._last_value = now
        missing = [i for i in range(self.count) if i not in self._indices]
        return False, missing[:BATCH]

    def _finish(self, complete: bool) -> None:
        self.active = False
        self._result = (dict(self.values), self.count or 0, complete)

    def take_result(self) -> tuple[dict[str, float], int, bool] | None:
        """(parameters, the count the autopilot reported, complete) once, when the read ended."""
        out, self._result = self._result, None
        return out
