"""Service log records onto the bus as foxglove.Log (warnings and above, rate-limited)."""

from __future__ import annotations

import logging
import threading
import time

from shared.messages import Log, Time

_LEVELS = {
    logging.DEBUG: 1,
    logging.INFO: 2,
    logging.WARNING: 3,
    logging.ERROR: 4,
    logging.CRITICAL: 5,
}


class BusLogHandler(logging.Handler):
    """Publishes records through ``publish(Log)``; at most ``burst`` per second."""

    def __init__(self, publish, clock, level: int = logging.INFO, burst: int = 20) -> None:
        super().__init__(level)
        self._publish, self._clock, self._burst = publish, clock, burst
        self._window, self._count = 0.0, 0
        self._lock = threading.Lock()
        self.suppressed = 0

    def emit(self, record: logging.LogRecord) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._window >= 1.0:
                self._window, self._count = now, 0
            self._count += 1
            if self._count > self._burst:
                self.suppressed += 1
                return
        try:
            level = (
                max(v for k, v in _LEVELS.items() if k <= record.levelno)
                if record.levelno >= 10
                else 0
            )
            self._publish(
                Log(
                    timestamp=Time.from_ns(self._clock.now_ns()),
                    level=level,
                    message=record.getMessage(),
                    name=record.name,
                    file=record.pathname,
                    line=record.lineno,
                )
            )
        except Exception:  # never let logging break the service
            self.handleError(record)
