"""COMMAND_LONG state machines: send, resend until answered, settle on what the autopilot says.

A command settles as accepted when the autopilot confirms it — an accepted COMMAND_ACK, or the
state it asked for seen in a HEARTBEAT (``confirm``) — rejected on a refusing COMMAND_ACK (with
the STATUSTEXT the autopilot gave as its reason), or timed out. Pure: the service sends what
``due`` returns and calls ``on_ack`` / ``on_state`` / ``expire`` with its clock's ``now``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub
from services.vehicle.state import VehicleState

Verdict = Literal["accepted", "rejected", "timeout"]
REASON_WINDOW_S = 2.0  # STATUSTEXTs this recent explain a refusal ("PreArm: ...")


@dataclass
class Outcome:
    verdict: Verdict
    detail: str
    value: float | None = None  # a parameter's value


class Refused(Exception):
    """A request the service will not act on; nothing was sent. ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


class Ticket:
    """Something the service will answer later: settles once, then calls ``on_done``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.outcome: Outcome | None = None
        self._on_done: Callable[[Outcome], None] | None = None

    @classmethod
    def done(cls, name: str, detail: str) -> Ticket:
        ticket = cls(name)
        ticket.settle("accepted", detail)
        return ticket

    def settle(self, verdict: Verdict, detail: str, value: float | None = None) -> None:
        if self.outcome is not None:
            return
        self.outcome = Outcome(verdict, detail, value)
        if self._on_done is not None:
            self._on_done(self.outcome)

    def when_done(self, callback: Callable[[Outcome], None]) -> None:
        if self.outcome is not None:
            callback(self.outcome)
        else:
            self._on_done = callback


class PendingCommand(Ticket):
    """One COMMAND_LONG in flight."""

    def __init__(
        self,
        name: str,
        command: int,
        params: tuple[float, ...],
        now: float,
        timeout_s: float,
        retry_s: float,
        confirm: Callable[[VehicleState], bool] | None = None,
        on_accept: Callable[[], None] | None = None,
    ) -> None:
        super().__init__(name)
        self.command, self.params = command, params
        self.started, self.deadline, self.retry_s = now, now + timeout_s, retry_s
        self.confirm, self.on_accept = confirm, on_accept
        self.next_send = now
        self.attempts = 0


@dataclass
class CommandTracker:
    """The COMMAND_LONGs in flight (one per command id: ACKs carry only the id)."""

    retry_s: float = 1.0
    pending: dict[int, PendingCommand] = field(default_factory=dict)
    texts: deque[tuple[float, str]] = field(default_factory=lambda: deque(maxlen=8))

    def submit(
        self,
        name: str,
        command: int,
        params: tuple[float, ...],
        now: float,
        timeout_s: float,
        confirm: Callable[[VehicleState], bool] | None = None,
        on_accept: Callable[[], None] | None = None,
    ) -> PendingCommand:
        """Start a command; ValueError if the same command is already in flight."""
        if command in self.pending:
            raise ValueError(f"another {self.pending[command].name} is in progress")
        cmd = PendingCommand(
            name, command, params, now, timeout_s, self.retry_s, confirm, on_accept
        )
        self.pending[command] = cmd
        return cmd

    def due(self, now: float) -> list[tuple[PendingCommand, int]]:
        """Commands to (re)send now, with their confirmation counter (0 first, then 1, 2, ...)."""
        out = []
        for cmd in self.pending.values():
            if cmd.outcome is None and cmd.next_send <= now < cmd.deadline:
                out.append((cmd, cmd.attempts))
                cmd.attempts += 1
                cmd.next_send = now + cmd.retry_s
        return out

    def on_text(self, text: str, now: float) -> None:
        self.texts.append((now, text))

    def _reason(self, cmd: PendingCommand, now: float) -> str:
        said = [
            t for at, t in self.texts if at >= cmd.started - 0.1 and now - at <= REASON_WINDOW_S
        ]
        return f" (autopilot says: {'; '.join(said)})" if said else ""

    def on_ack(
        self, command: int, result: int, now: float, state: VehicleState
    ) -> PendingCommand | None:
        cmd = self.pending.get(command)
        if cmd is None or cmd.outcome is not None:
            return None
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            cmd.next_send = cmd.deadline  # answered: no resend, wait for the final ACK
            return None
        del self.pending[command]
        if result == mavlink.MAV_RESULT_ACCEPTED:
            if cmd.on_accept is not None:
                cmd.on_accept()
            cmd.settle("accepted", f"{cmd.name}: COMMAND_ACK {ardusub.result_name(result)}")
        elif cmd.confirm is not None and cmd.confirm(state):
            cmd.settle("accepted", f"{cmd.name}: already so")
        else:
            cmd.settle(
                "rejected",
                f"COMMAND_ACK result {ardusub.result_name(result)} for {cmd.name}"
                f"{self._reason(cmd, now)}",
            )
        return cmd

    def on_state(self, state: VehicleState) -> None:
        """After a HEARTBEAT: settle the commands whose asked-for state is now seen."""
        for command, cmd in list(self.pending.items()):
            if cmd.confirm is not None and cmd.confirm(state):
                del self.pending[command]
                cmd.settle("accepted", f"{cmd.name}: confirmed by HEARTBEAT")

    def expire(self, now: float) -> None:
        for command, cmd in list(self.pending.items()):
            if now >= cmd.deadline:
                del self.pending[command]
                cmd.settle(
                    "timeout",
                    f"{cmd.name}: no answer from the autopilot within "
                    f"{cmd.deadline - cmd.started:.1f} s ({cmd.attempts} sent)"
                    f"{self._reason(cmd, now)}",
                )

    def fail_all(self, reason: str) -> None:
        for command, cmd in list(self.pending.items()):
            del self.pending[command]
            cmd.settle("rejected", reason)


class PendingParam(Ticket):
    """A PARAM_REQUEST_READ (``value`` None) or PARAM_SET waiting for its PARAM_VALUE."""

    def __init__(self, param: str, value: float | None, now: float, timeout_s: float) -> None:
        super().__init__(f"param {param}")
        self.param, self.value = param, value
        self.started, self.deadline = now, now + timeout_s
        self.next_send = now
        self.reported: float | None = None


@dataclass
class ParamTracker:
    """Parameter reads and sets, answered by the PARAM_VALUE that names them."""

    retry_s: float = 1.0
    pending: dict[str, PendingParam] = field(default_factory=dict)

    def submit(self, param: str, value: float | None, now: float, timeout_s: float) -> PendingParam:
        if param in self.pending:
            raise ValueError(f"a request for {param} is already in progress")
        p = self.pending[param] = PendingParam(param, value, now, timeout_s)
        return p

    def due(self, now: float) -> list[PendingParam]:
        out = [p for p in self.pending.values() if now >= p.next_send]
        for p in out:
            p.next_send = now + self.retry_s
        return out

    def on_value(self, param: str, value: float) -> None:
        p = self.pending.get(param.upper())
        if p is None:
            return
        p.reported = value
        # a set is confirmed by the new value (an older PARAM_VALUE may still be on the way)
        if p.value is None or math.isclose(value, p.value, rel_tol=1e-6, abs_tol=1e-6):
            del self.pending[p.param]
            p.settle("accepted", f"{p.param} = {value:g}", value)

    def expire(self, now: float) -> None:
        for name, p in list(self.pending.items()):
            if now >= p.deadline:
                del self.pending[name]
                if p.reported is not None:
                    p.settle(
                        "rejected",
                        f"the autopilot reports {name} = {p.reported:g}, not {p.value:g}",
                    )
                else:
                    p.settle(
                        "timeout",
                        f"no PARAM_VALUE for {name} within {p.deadline - p.started:.1f} s "
                        "(is it a parameter of this autopilot?)",
                    )

    def fail_all(self, reason: str) -> None:
        for name, p in list(self.pending.items()):
            del self.pending[name]
            p.settle("rejected", reason)
