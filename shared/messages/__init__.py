"""Every seapick message type, in one place.

Domain modules (core, foxglove, vehicle, arm, camera, mission, ...) each define their types;
this package re-exports them and keeps the registry by schema name. Import types from here:
``from shared.messages import VehicleTelemetry``.
"""

from __future__ import annotations

import msgspec

from shared.messages.arm import *  # noqa: F403
from shared.messages.base import FoxgloveMessage, Message, Time, now_ns
from shared.messages.camera import *  # noqa: F403
from shared.messages.codec import (
    DecodeError,
    decode,
    encode,
    encoding_of,
    json_schema,
    json_schema_bytes,
    schema_name,
)
from shared.messages.core import (
    Accepted,
    Clock,
    ClockAck,
    CommandError,
    Empty,
    Health,
    HistoryRequest,
    HistorySample,
)
from shared.messages.foxglove import (
    CameraCalibration,
    CompressedImage,
    CompressedVideo,
    FrameTransform,
    FrameTransforms,
    Log,
    SceneUpdate,
)
from shared.messages.logger import *  # noqa: F403
from shared.messages.mission import *  # noqa: F403
from shared.messages.servo import *  # noqa: F403
from shared.messages.sim import *  # noqa: F403
from shared.messages.teleop import *  # noqa: F403
from shared.messages.tether import *  # noqa: F403
from shared.messages.vehicle import *  # noqa: F403

__all__ = [
    "Accepted",
    "CameraCalibration",
    "Clock",
    "ClockAck",
    "CommandError",
    "CompressedImage",
    "CompressedVideo",
    "DecodeError",
    "Empty",
    "FoxgloveMessage",
    "FrameTransform",
    "FrameTransforms",
    "Health",
    "HistoryRequest",
    "HistorySample",
    "Log",
    "Message",
    "SceneUpdate",
    "Time",
    "decode",
    "encode",
    "encoding_of",
    "json_schema",
    "json_schema_bytes",
    "now_ns",
    "registry",
    "schema_name",
]


def registry() -> dict[str, type]:
    """Every message type by schema name (the types that have a ``__schema__``)."""
    out: dict[str, type] = {}
    stack = list(msgspec.Struct.__subclasses__())
    while stack:
        cls = stack.pop()
        stack.extend(cls.__subclasses__())
        name = cls.__dict__.get("__schema__") or getattr(cls, "__schema__", "")
        if name and cls.__module__.startswith("shared.messages"):
            out.setdefault(name, cls)
    return out
