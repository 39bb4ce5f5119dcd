"""JSON wire codec: bytes <-> typed messages, encodings and JSON Schemas.

Decoding validates (types, bounds, required fields) and raises ``DecodeError`` with the reason;
the bus turns that into a dropped, counted, logged sample, never an exception in service code.
"""

from __future__ import annotations

import functools
from typing import Any, TypeVar

import msgspec

T = TypeVar("T")

_encoder = msgspec.json.Encoder()


class DecodeError(ValueError):
    """A payload that is not valid JSON for its type; the message says why."""


def schema_name(msg_type: type) -> str:
    name = getattr(msg_type, "__schema__", "")
    if not name:
        raise TypeError(f"{msg_type.__name__} has no __schema__ name")
    return name


def encoding_of(msg_type: type) -> str:
    """The Zenoh encoding string, e.g. ``application/json;seapick.VehicleTelemetry``."""
    return f"application/json;{schema_name(msg_type)}"


def encode(msg: Any) -> bytes:
    return _encoder.encode(msg)


@functools.cache
def _decoder(msg_type: type) -> msgspec.json.Decoder:
    return msgspec.json.Decoder(msg_type)


def decode(data: bytes | bytearray | memoryview, msg_type: type[T]) -> T:
    try:
        return _decoder(msg_type).decode(data)
    except msgspec.ValidationError as exc:
        raise DecodeError(f"invalid {schema_name(msg_type)}: {exc}") from None
    except msgspec.DecodeError as exc:
        raise DecodeError(f"malformed JSON for {schema_name(msg_type)}: {exc}") from None


@functools.cache
def json_schema(msg_type: type) -> dict[str, Any]:
    """A self-contained JSON Schema (draft 2020-12) generated from the type.

    Definitions are inlined under ``$defs`` and the root is the object itself (Foxglove wants a
    root ``type: object``). ``bytes`` fields are strings with ``contentEncoding: base64``.
    """
    root = msgspec.json.schema(msg_type)
    defs = root.pop("$defs", {})
    ref = root.get("$ref", "")
    if ref.startswith("#/$defs/"):
        root = dict(defs[ref.rsplit("/", 1)[1]])
    root["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    root["title"] = schema_name(msg_type)
    if defs:
        root["$defs"] = defs
    return root


def json_schema_bytes(msg_type: type) -> bytes:
    return msgspec.json.encode(json_schema(msg_type))
