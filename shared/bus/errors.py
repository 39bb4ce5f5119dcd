"""Errors a command request can end with (the answer is never an "ok" carrying an error)."""

from __future__ import annotations


class CommandFailed(RuntimeError):
    """Base: the command was not accepted. ``reason`` says why."""

    code = "internal"

    def __init__(self, key: str, reason: str) -> None:
        self.key, self.reason = key, reason
        super().__init__(f"{key}: {reason}")


class CommandRejected(CommandFailed):
    """The service decoded the command and refused it (e.g. autopilot link lost)."""

    code = "rejected"


class CommandInvalid(CommandFailed):
    """The request did not decode or validate."""

    code = "invalid"


class CommandTimeout(CommandFailed):
    """No answer in time (the service may still act on it)."""

    code = "timeout"


class CommandUnavailable(CommandFailed):
    """No service serves that key."""

    code = "unavailable"


BY_CODE = {
    c.code: c
    for c in (CommandRejected, CommandInvalid, CommandTimeout, CommandUnavailable, CommandFailed)
}


class Reject(Exception):
    """Raised by a command handler to answer with a rejection and its reason."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)
