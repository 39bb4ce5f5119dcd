"""Reconnect delays: doubling from ``first_s`` up to ``max_s``, back to ``first_s`` after a
success (pure)."""

from __future__ import annotations


class Backoff:
    def __init__(self, first_s: float = 0.5, max_s: float = 5.0) -> None:
        if not 0 < first_s <= max_s:
            raise ValueError(f"backoff needs 0 < first_s <= max_s, got {first_s}, {max_s}")
        self.first_s, self.max_s = first_s, max_s
        self.next_s = first_s
        self.failures = 0

    def failed(self) -> float:
        """Record a failure; returns how long to wait before the next attempt."""
        delay = self.next_s
        self.failures += 1
        self.next_s = min(self.next_s * 2, self.max_s)
        return delay

    def succeeded(self) -> None:
        self.next_s = self.first_s
        self.failures = 0
