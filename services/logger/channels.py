"""Zenoh samples -> MCAP channels and schemas (pure: no I/O).

One MCAP channel per key expression; its topic is the Zenoh key itself (``seapick/rov1/...``),
so a replay republishes on exactly the recorded keys. The Zenoh encoding
``application/json;<schema name>`` names the type; its schema comes from the message type
(``shared.messages.json_schema``), never from a sample. A JSON sample whose schema name seapick
does not know gets a permissive ``{"type": "object"}`` schema under that name; a sample that is
not JSON is kept byte for byte on a channel without schema, with its Zenoh encoding in the
channel metadata. The logger counts both.

Foxglove reads a JSON Schema only as far as its own parser goes (every property needs a
``type``; no ``$ref``, ``anyOf``, ``null``, tuples or arrays of arrays), and refuses the whole
channel otherwise. ``foxglove_schema`` rewrites a schema into that subset:

- a nullable field (``X | None``: ``anyOf [X, {"type": "null"}]``) becomes X's readable form
  marked ``"nullable": true`` (OpenAPI's keyword; Foxglove and validators ignore it), so
  Foxglove plots it and shows a null as no value;
- what Foxglove cannot read at all (``tuple[int, str]``, ``int | str``, arrays of arrays) moves
  into an object-level ``allOf`` that Foxglove ignores and validators still apply.

``validation_schema`` turns ``nullable`` back into ``anyOf [X, null]``: with it, a Foxglove
schema validates exactly the documents the type's own schema validates (``seapick log info
--validate`` and the tests use it). A validator given the declared schema as is refuses a null
where the type allows one, and nothing else.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import msgspec

from shared.messages import json_schema, registry

JSON_MIME = "application/json"
# MCAP's well-known message encodings for the Zenoh mime types seapick may meet.
_MCAP_ENCODING = {
    "application/cdr": "cdr",
    "application/protobuf": "protobuf",
    "application/cbor": "cbor",
    "application/flatbuffers": "flatbuffer",
}
_FOXGLOVE_SCALARS = {"boolean", "string", "number", "integer"}

ChannelStatus = Literal["known", "unknown_schema", "not_json"]


def split_encoding(encoding: str) -> tuple[str, str]:
    """``application/json;seapick.X`` -> (``application/json``, ``seapick.X``)."""
    mime, _, schema = encoding.partition(";")
    return mime.strip(), schema.strip()


@dataclass(frozen=True)
class ChannelSpec:
    """How one key (with one Zenoh encoding) is written to MCAP."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str  # "jsonschema", or "" for a channel without schema
    schema_data: bytes
    status: ChannelStatus
    metadata: dict[str, str] = field(default_factory=dict)


class ChannelCatalog:
    """Channel specs by (key, encoding), schemas built once per schema name."""

    def __init__(self, types: Mapping[str, type] | None = None) -> None:
        self._types = dict(registry() if types is None else types)
        self._schemas: dict[str, tuple[bytes, ChannelStatus]] = {}
        self._specs: dict[tuple[str, str], ChannelSpec] = {}

    def spec(self, key: str, encoding: str) -> ChannelSpec:
        found = self._specs.get((key, encoding))
        if found is None:
            found = self._specs[(key, encoding)] = self._make(key, encoding)
        return found

    def schema(self, name: str) -> tuple[bytes, ChannelStatus]:
        """The MCAP schema bytes for a JSON schema name, and whether seapick knows it."""
        found = self._schemas.get(name)
        if found is None:
            msg_type = self._types.get(name)
            if msg_type is None:
                data, status = permissive_schema(name), "unknown_schema"
            else:
                data, status = schema_bytes(msg_type), "known"
            found = self._schemas[name] = (data, status)
        return found

    def _make(self, key: str, encoding: str) -> ChannelSpec:
        mime, name = split_encoding(encoding)
        meta = {"zenoh_encoding": encoding}
        if mime == JSON_MIME:
            name = name or "json"
            data, status = self.schema(name)
            return ChannelSpec(key, "json", name, "jsonschema", data, status, meta)
        return ChannelSpec(
            key, _MCAP_ENCODING.get(mime, mime or "zenoh/bytes"), name, "", b"", "not_json", meta
        )


def schema_bytes(msg_type: type) -> bytes:
    """The JSON Schema declared in MCAP for a message type (Foxglove-readable)."""
    return json.dumps(foxglove_schema(json_schema(msg_type)), separators=(",", ":")).encode()


def permissive_schema(name: str) -> bytes:
    return json.dumps({"type": "object", "title": name, "properties": {}}).encode()


# -- the Foxglove subset -----------------------------------------------------------------


def inline_refs(schema: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``schema`` with every ``#/$defs/...`` reference replaced by its definition."""
    defs = schema.get("$defs", {})

    def resolve(node: Any, seen: tuple[str, ...]) -> Any:
        if isinstance(node, list):
            return [resolve(n, seen) for n in node]
        if not isinstance(node, dict):
            return node
        ref = node.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            name = ref.rsplit("/", 1)[1]
            if name in seen:
                raise ValueError(f"recursive schema through {name}: cannot inline")
            merged = {**defs[name], **{k: v for k, v in node.items() if k != "$ref"}}
            return resolve(merged, (*seen, name))
        return {k: resolve(v, seen) for k, v in node.items() if k != "$defs"}

    out = resolve(schema, ())
    for key in ("$schema", "title"):
        if key in schema:
            out[key] = schema[key]
    return out


def foxglove_schema(schema: dict[str, Any]) -> dict[str, Any]:
    """Rewrite an object schema into what Foxglove's JSON Schema parser reads.

    The result validates exactly the documents the input validates.
    """
    root = inline_refs(schema)
    if root.get("type") != "object":
        raise ValueError(f"Foxglove needs an object schema at the root, got {root.get('type')!r}")
    return _object(root)


def _object(node: dict[str, Any]) -> dict[str, Any]:
    out = copy.copy(node)
    readable: dict[str, Any] = {}
    hidden: dict[str, Any] = {}
    for name, prop in node.get("properties", {}).items():
        converted = _property(prop)
        if converted is None:
            hidden[name] = prop
        else:
            readable[name] = converted
    out["properties"] = readable
    if hidden:
        extra: dict[str, Any] = {"properties": hidden}
        if node.get("additionalProperties") is False:  # it must see every name: moved along
            del out["additionalProperties"]
            extra = {"properties": {**dict.fromkeys(readable, True), **hidden},
                     "additionalProperties": False}  # fmt: skip
        out["allOf"] = [*node.get("allOf", []), extra]
    return out


def _property(prop: dict[str, Any]) -> dict[str, Any] | None:
    """The Foxglove-readable form of one property schema, or None if there is none."""
    nullable = _nullable_branch(prop)
    if nullable is not None:
        inner = _property(nullable)
        if inner is None:
            return None
        outer = {k: v for k, v in prop.items() if k != "anyOf"}
        return {**inner, **outer, "nullable": True}
    prop = _typed_enum(prop)
    kind = prop.get("type")
    if kind in _FOXGLOVE_SCALARS:
        if (
            prop.get("contentEncoding") not in (None, "base64")
            or kind != "string"
            and "contentEncoding" in prop
        ):
            return None
        return prop
    if kind == "object":
        return _object(prop)
    if kind == "array":
        items = _array_items(prop)
        if items is None:
            return None
        out = {k: v for k, v in prop.items() if k not in ("prefixItems", "items")}
        out["items"] = items
        return out
    return None


def _nullable_branch(prop: dict[str, Any]) -> dict[str, Any] | None:
    """X of ``{"anyOf": [X, {"type": "null"}]}`` (either order), else None."""
    options = prop.get("anyOf")
    if not isinstance(options, list) or len(options) != 2 or "type" in prop:
        return None
    rest = [o for o in options if o != {"type": "null"}]
    return rest[0] if len(rest) == 1 and isinstance(rest[0], dict) else None


def validation_schema(schema: Any) -> Any:
    """A Foxglove schema for validators: every ``"nullable": true`` node becomes
    ``anyOf [node, {"type": "null"}]`` again (what the type's own schema says)."""
    if isinstance(schema, list):
        return [validation_schema(s) for s in schema]
    if not isinstance(schema, dict):
        return schema
    nullable = schema.get("nullable") is True  # (a field named "nullable" maps to a dict)
    out = {k: validation_schema(v) for k, v in schema.items() if not (nullable and k == "nullable")}
    if nullable:
        keep = {k: out.pop(k) for k in ("default", "description", "title") if k in out}
        return {"anyOf": [out, {"type": "null"}], **keep}
    return out


def _array_items(prop: dict[str, Any]) -> dict[str, Any] | None:
    items = prop.get("items")
    prefix = prop.get("prefixItems")
    if prefix is not None:
        # A fixed-length tuple of one type is an array of that type with the same bounds.
        same = all(p == prefix[0] for p in prefix)
        fixed = prop.get("minItems") == prop.get("maxItems") == len(prefix) and items is False
        if not (prefix and same and fixed):
            return None
        items = prefix[0]
    if not isinstance(items, dict):
        return None
    items = _typed_enum(items)
    kind = items.get("type")
    if kind in _FOXGLOVE_SCALARS and "contentEncoding" not in items:
        return items
    if kind == "object":
        return _object(items)
    return None


def _typed_enum(prop: dict[str, Any]) -> dict[str, Any]:
    """``{"enum": [...]}`` of one JSON type gets that ``type`` (same documents validate)."""
    values = prop.get("enum")
    if "type" in prop or not isinstance(values, list) or not values:
        return prop
    kinds = {_json_type(v) for v in values}
    if len(kinds) != 1 or None in kinds:
        return prop
    return {**prop, "type": kinds.pop()}


def _json_type(value: Any) -> str | None:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    return None


# -- stamps ------------------------------------------------------------------------------


class _Time(msgspec.Struct):
    sec: int = 0
    nsec: int = 0


class _Stamped(msgspec.Struct):
    timestamp: _Time | None = None


class _Probe(msgspec.Struct):
    """The fields that carry a message's stamp, in seapick and Foxglove types; the rest (an
    image's data, say) is skipped by the decoder, not decoded."""

    stamp_ns: int | None = None
    timestamp: _Time | None = None
    transforms: list[_Stamped] = []
    entities: list[_Stamped] = []
    sequence: int | None = None


_probe = msgspec.json.Decoder(_Probe)


@dataclass(frozen=True)
class Stamp:
    publish_time_ns: int
    sequence: int | None  # a publisher's frame counter (foxglove.CompressedImage.sequence)


def probe_stamp(payload: bytes, default_ns: int) -> Stamp:
    """The message stamp of a JSON payload (``default_ns`` when it has none or is not JSON)."""
    try:
        p = _probe.decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return Stamp(default_ns, None)
    if p.stamp_ns is not None and p.stamp_ns > 0:
        return Stamp(p.stamp_ns, p.sequence)
    times = [p.timestamp] if p.timestamp is not None else []
    times += [s.timestamp for s in (*p.transforms, *p.entities) if s.timestamp is not None]
    stamp = max((t.sec * 1_000_000_000 + t.nsec for t in times), default=0)
    return Stamp(stamp if stamp > 0 else default_ns, p.sequence)
