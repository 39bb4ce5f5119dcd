"""Base types for every seapick message.

Messages are msgspec Structs: typed, validated on decode, and encoded as JSON on the wire with
the Zenoh encoding ``application/json;<schema name>``. The schema name is the type's
``__schema__`` (``seapick.VehicleTelemetry``, or a Foxglove well-known name such as
``foxglove.CompressedImage``). No transport is imported here.
"""

from __future__ import annotations

import time
from typing import Annotated, ClassVar

import msgspec

# A finite float: JSON has no NaN/inf, and msgspec refuses them on decode, so fields typed
# float are finite on the wire. Bounds are added per field with msgspec.Meta.
Meters = Annotated[float, msgspec.Meta(description="metres")]
Seconds = Annotated[float, msgspec.Meta(description="seconds")]
Radians = Annotated[float, msgspec.Meta(description="radians")]
Pascals = Annotated[float, msgspec.Meta(description="pascals")]
StampNs = Annotated[int, msgspec.Meta(ge=0, description="time stamp, ns since the Unix epoch")]


def now_ns() -> int:
    """Wall-clock stamp in ns; services use their Clock's ``now_ns`` instead."""
    return time.time_ns()


class Message(msgspec.Struct, kw_only=True, forbid_unknown_fields=False):
    """A seapick message: every type has a stamp in ns (``stamp_ns``)."""

    __schema__: ClassVar[str] = ""
    stamp_ns: StampNs = 0

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if "__schema__" not in cls.__dict__:
            cls.__schema__ = f"seapick.{cls.__name__}"


class Time(msgspec.Struct):
    """Foxglove's time: seconds and nanoseconds since the epoch."""

    sec: Annotated[int, msgspec.Meta(ge=0)]
    nsec: Annotated[int, msgspec.Meta(ge=0, lt=1_000_000_000)]

    @classmethod
    def from_ns(cls, stamp_ns: int) -> Time:
        return cls(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)

    def to_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nsec


class FoxgloveMessage(msgspec.Struct, kw_only=True):
    """A Foxglove well-known schema: field for field, under its own name.

    Its stamp is Foxglove's ``timestamp``; ``stamp_ns`` reads it so code treats every message
    alike.
    """

    __schema__: ClassVar[str] = ""
    timestamp: Time

    @property
    def stamp_ns(self) -> int:
        return self.timestamp.to_ns()
