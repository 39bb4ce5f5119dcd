"""Messages of the logger domain: the recorder's status and the dive command."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__ = ["DiveReply", "DiveRequest", "LoggerStatus"]

DiveAction = Literal["start", "stop", "split"]


class LoggerStatus(Message):
    """What the dive recorder is doing, 1 Hz on ``logger/status``.

    ``dropped`` counts samples the logger had to throw away because the disk could not keep up
    (its queue was full); ``queue_fill`` is how full that queue is now (0..1).
    """

    recording: bool
    dive_id: str = ""
    part: Annotated[int, msgspec.Meta(ge=0)] = 0
    path: str = ""
    trigger: str = ""
    messages: Annotated[int, msgspec.Meta(ge=0)] = 0
    bytes: Annotated[int, msgspec.Meta(ge=0)] = 0
    dropped: Annotated[int, msgspec.Meta(ge=0)] = 0
    channels: Annotated[int, msgspec.Meta(ge=0)] = 0
    queue_fill: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.0


class DiveRequest(Message):
    """Start or stop a dive by hand, or start a new part now (``split``).

    ``note`` is stored in the dive's metadata record.
    """

    action: DiveAction
    note: str = ""


class DiveReply(Message):
    """The recorder's state after a ``DiveRequest``."""

    recording: bool
    dive_id: str = ""
    part: Annotated[int, msgspec.Meta(ge=0)] = 0
    path: str = ""
