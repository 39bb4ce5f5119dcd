"""The telemetry streams a GCS asks for, each confirmed: MAV_CMD_SET_MESSAGE_INTERVAL one at a
time (a COMMAND_ACK names only the command, not the message, so only one may be in flight),
resent when unanswered, asked afresh on every (re)connect and autopilot reboot. Pure."""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub

RETRY_S = 1.0  # resend an unanswered SET_MESSAGE_INTERVAL after this (service clock)
ATTEMPTS = 5  # then give up on that message until the next (re)connect


def message_name(msgid: int) -> str:
    cls = mavlink.mavlink_map.get(msgid)
    return cls.msgname if cls is not None else f"message {msgid}"


@dataclass
class StreamRequests:
    """``streams``: (msgid, rate Hz). ``restart`` on connect; ``due`` gives what to send now;
    ``on_ack`` takes each SET_MESSAGE_INTERVAL COMMAND_ACK."""

    streams: tuple[tuple[int, float], ...] = ()
    retry_s: float = RETRY_S
    attempts: int = ATTEMPTS
    confirmed: set[int] = field(default_factory=set)
    refused: dict[int, str] = field(default_factory=dict)  # msgid -> why (ACK result / no ACK)
    refusals: int = 0  # refusing ACKs and unanswered requests, over the service's life
    requests: int = 0  # SET_MESSAGE_INTERVALs sent, resends included
    _queue: list[tuple[int, float]] = field(default_factory=list)
    _current: tuple[int, float] | None = None
    _sent_at: float = 0.0
    _tries: int = 0

    def restart(self) -> None:
        """Ask for every stream again (a (re)connect or a rebooted autopilot)."""
        self._queue = list(self.streams)
        self._current = None
        self.confirmed.clear()
        self.refused.clear()

    @property
    def done(self) -> bool:
        return self._current is None and not self._queue

    def due(self, now: float) -> tuple[list[tuple[int, float]], list[str]]:
        """(the requests to send now, notes to log)."""
        notes: list[str] = []
        if self._current is not None and now - self._sent_at >= self.retry_s:
            if self._tries < self.attempts:
                self._tries += 1
                self._sent_at = now
                self.requests += 1
                return [self._current], notes
            msgid = self._current[0]
            self.refused[msgid] = f"no COMMAND_ACK after {self._tries} requests"
            self.refusals += 1
            notes.append(
                f"the autopilot never answered SET_MESSAGE_INTERVAL for {message_name(msgid)} "
                f"({self._tries} requests): that stream may be missing"
            )
            self._current = None
        if self._current is None and self._queue:
            self._current = self._queue.pop(0)
            self._sent_at, self._tries = now, 1
            self.requests += 1
            return [self._current], notes
        return [], notes

    def on_ack(self, result: int) -> str | None:
        """The COMMAND_ACK of the request in flight; returns a note when it was refused."""
        if self._current is None:
            return None
        msgid = self._current[0]
        self._current = None
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.confirmed.add(msgid)
            return None
        why = ardusub.result_name(result)
        self.refused[msgid] = why
        self.refusals += 1
        return f"the autopilot refused to stream {message_name(msgid)} ({why})"
