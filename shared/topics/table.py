"""The topic table's row type and key building. No transport is imported here."""

from __future__ import annotations

import re
import string
from dataclasses import dataclass, field
from typing import Literal

# Message classes set Zenoh priority and congestion control (see shared/bus/qos.py):
#   command   - request/reply commands: high priority, BLOCK (never dropped)
#   telemetry - state streams that control depends on: high priority, BLOCK
#   video     - camera frames: low priority, DROP (a slow reader loses frames, never delays)
#   log       - logs, health, events: normal priority, BLOCK
QosClass = Literal["command", "telemetry", "video", "log"]
Kind = Literal["publish", "command"]
# Who may write a key (put it, query it, serve it): the router's ACL is generated from this mark
# (shared/security/acl.py, which says which identity is allowed what). Reading is open to every
# identity. The defaults fail closed: a stream is ``state``, a command is ``control``.
#   state   - a service's stream others act on (telemetry, targets, ...): commanders publish
#   report  - a process's report about itself (health, logs, recorder status): anyone publishes
#   query   - a request that changes nothing (camera info, snapshot, history): anyone asks
#   control - changes what the vehicle, the arm or a service does (commands, recording, sim
#             injections, the sim clock): commanders only
#   pilot   - drives the vehicle by hand or decides who does (vehicle/manual, the control
#             lease, the surface heartbeat): the pilot's station only
Access = Literal["state", "report", "query", "control", "pilot"]
ACCESS_CLASSES: tuple[Access, ...] = ("pilot", "control", "state", "query", "report")

_PARAM = re.compile(r"\{(\w+)\}")
_SEGMENT = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class Topic:
    """One row of the topic table.

    ``key`` is relative to ``seapick/<vehicle>/`` and starts with the owning service's name;
    ``{name}`` parts are filled in at run time (e.g. the camera name).
    kind ``publish``: a stream of ``type``; kind ``command``: a queryable that takes a ``type``
    request and answers ``reply`` (or an error reply with a ``CommandError``).
    ``access``: who may write it (see ``Access``); None: ``state`` for a stream, ``control``
    for a command. ``latched``: a stream published once (or seldom) whose newest sample a
    subscriber that joins later still gets, exactly once (shared/bus/join.py).
    """

    key: str
    type: type
    kind: Kind = "publish"
    qos: QosClass = "telemetry"
    rate_hz: float | None = None
    publisher: str = ""
    subscribers: tuple[str, ...] = ()
    reply: type | None = None
    description: str = ""
    access: Access | None = None
    latched: bool = False
    params: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(_PARAM.findall(self.key)))
        if self.kind == "command" and self.reply is None:
            raise ValueError(f"command topic {self.key} needs a reply type")
        if self.access is None:
            object.__setattr__(self, "access", "control" if self.kind == "command" else "state")
        elif self.access not in ACCESS_CLASSES:
            raise ValueError(
                f"topic {self.key}: access {self.access!r} is none of {', '.join(ACCESS_CLASSES)}"
            )
        elif self.kind == "publish" and self.access == "query":
            raise ValueError(f"topic {self.key}: a stream cannot be access 'query'")
        if self.latched and self.kind != "publish":
            raise ValueError(f"command topic {self.key}: only a stream can be latched")
        if self.kind == "command" and self.access in ("state", "report"):
            raise ValueError(f"command topic {self.key}: access {self.access!r} is for streams")

    @property
    def service(self) -> str:
        return self.key.split("/", 1)[0]

    def relative(self, **params: str) -> str:
        missing = set(self.params) - params.keys()
        if missing:
            raise KeyError(f"topic {self.key} needs {', '.join(sorted(missing))}")
        for name, value in params.items():
            if not _SEGMENT.match(str(value)):
                raise ValueError(f"bad {name} {value!r} for topic {self.key}: use [A-Za-z0-9_.-]")
        return string.Formatter().vformat(self.key, (), params)

    def pattern(self) -> str:
        """The key with each ``{param}`` as ``*`` (a Zenoh key expression)."""
        return _PARAM.sub("*", self.key)


def full_key(vehicle: str, relative: str) -> str:
    if not _SEGMENT.match(vehicle):
        raise ValueError(f"bad vehicle id {vehicle!r}: use [A-Za-z0-9_.-]")
    return f"seapick/{vehicle}/{relative}"


def alive_key(vehicle: str, service: str) -> str:
    return full_key(vehicle, f"@alive/{service}")
