"""A service's health: state, last error, counters; published at 1 Hz by the runtime."""

from __future__ import annotations

import os
import time
from collections import Counter

from shared.messages import Health as HealthMsg
from shared.messages.core import HealthState


class Health:
    def __init__(self, service: str) -> None:
        self.service = service
        self.state: HealthState = "starting"
        self.last_error = ""
        self.counters: Counter[str] = Counter()
        self.figures: dict[str, float] = {}
        self._start = time.monotonic()

    def ok(self) -> None:
        self.state = "ok"

    def degraded(self, reason: str) -> None:
        self.state, self.last_error = "degraded", reason

    def error(self, reason: str) -> None:
        self.state, self.last_error = "error", reason

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] += n

    def message(self, stamp_ns: int, extra: dict[str, int] | None = None) -> HealthMsg:
        counters = dict(self.counters)
        if extra:
            counters.update(extra)
        return HealthMsg(
            stamp_ns=stamp_ns,
            service=self.service,
            state=self.state,
            pid=os.getpid(),
            uptime_s=time.monotonic() - self._start,
            last_error=self.last_error,
            counters=counters,
            figures=dict(self.figures),
        )
