"""The lockstep clock's barrier (pure): who must acknowledge a tick before time moves on.

Members of a phase are the participants the launch expects (``SEAPICK_LOCKSTEP_PARTICIPANTS``,
set by the launcher) plus every process that declared itself a participant on the bus (its
liveliness token ``seapick/<vehicle>/@lockstep/<phase>/<instance>``). An expected participant
that died is still waited for: the dive pauses until it is back, it never runs on without it.
A participant that was not expected (a test's, or one started by hand) is waited for while it
is alive.
"""

from __future__ import annotations


class Barrier:
    def __init__(self, expected: dict[str, str] | None = None) -> None:
        self.expected = dict(expected or {})
        self.alive: dict[str, str] = {}
        self.acked: dict[tuple[str, str], int] = {}  # (instance, phase) -> last tick acked

    def joined(self, instance: str, phase: str) -> None:
        self.alive[instance] = phase

    def left(self, instance: str) -> None:
        self.alive.pop(instance, None)
        for key in [k for k in self.acked if k[0] == instance]:
            del self.acked[key]  # a restarted process must acknowledge afresh

    def ack(self, instance: str, tick: int, phase: str) -> None:
        key = (instance, phase)
        self.acked[key] = max(self.acked.get(key, -1), tick)

    def members(self, phase: str) -> list[str]:
        names = {i for i, p in self.expected.items() if p == phase}
        names |= {i for i, p in self.alive.items() if p == phase}
        return sorted(names)

    def waiting(self, tick: int, phase: str) -> list[str]:
        """The members of ``phase`` that have not acknowledged ``tick`` yet."""
        return [i for i in self.members(phase) if self.acked.get((i, phase), -1) < tick]
