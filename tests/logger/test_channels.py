"""Channel specs, the Foxglove-readable JSON Schemas and message stamps (pure)."""

from __future__ import annotations

import json
from typing import Literal

import jsonschema
import msgspec
import pytest

from services.logger.channels import (
    ChannelCatalog,
    foxglove_schema,
    inline_refs,
    probe_stamp,
    schema_bytes,
    validation_schema,
)
from shared.messages import (
    CompressedImage,
    FrameTransform,
    FrameTransforms,
    Message,
    SceneUpdate,
    Time,
    VehicleTelemetry,
    encode,
    json_schema,
    registry,
)
from shared.messages.foxglove import Duration, Quaternion, SceneEntity, Vector3


def foxglove_parse(schema: dict, path: str = "") -> None:
    """What Foxglove's JSON Schema reader accepts (@foxglove/mcap-support parseJsonSchema):
    an object with properties, each of type boolean/string/number/integer/object/array, base64
    only on strings, arrays of scalars or objects, enums as oneOf of numeric consts."""
    if schema.get("type") != "object":
        raise ValueError(f"{path or '<root>'}: expected type object, got {schema.get('type')!r}")
    for name, field in schema["properties"].items():  # KeyError if missing: as Foxglove fails
        where = f"{path}.{name}" if path else name
        if "oneOf" in field:
            if not all(isinstance(a.get("const"), int | float) for a in field["oneOf"]):
                raise ValueError(f"{where}: oneOf must be numeric consts")
            continue
        kind = field.get("type")
        if kind == "string":
            if field.get("contentEncoding") not in (None, "base64"):
                raise ValueError(f"{where}: contentEncoding")
        elif kind in ("boolean", "number", "integer"):
            pass
        elif kind == "object":
            foxglove_parse(field, where)
        elif kind == "array":
            item = field["items"]
            if item.get("type") == "object":
                foxglove_parse(item, where + "[]")
            elif (
                item.get("type") not in ("boolean", "string", "number", "integer")
                or "contentEncoding" in item
            ):
                raise ValueError(f"{where}: array items {item}")
        else:
            raise ValueError(f"{where}: unsupported type {kind!r}")


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_message_type_has_a_schema_foxglove_can_read(name):
    schema = json.loads(schema_bytes(registry()[name]))
    foxglove_parse(schema)
    assert schema["title"] == name and "$ref" not in json.dumps(schema)
    jsonschema.Draft202012Validator.check_schema(schema)


def test_the_msgspec_schema_itself_is_not_readable_by_foxglove():
    # why foxglove_schema exists: $ref and nullable fields break Foxglove's reader
    with pytest.raises((ValueError, KeyError)):
        foxglove_parse(inline_refs(json_schema(VehicleTelemetry)))


class Odd(Message):
    __schema__ = "test.Odd"
    vec: tuple[float, float, float]
    pair: tuple[int, str] = (0, "")
    maybe: float | None = None
    either: int | str = 0
    table: dict[str, int] = {}
    grid: list[list[float]] = []
    blobs: list[bytes] = []
    blob: bytes = b""
    mode: Literal["a", "b"] = "a"
    level: Literal[1, 2, 3] = 1


GOOD = [
    Odd(vec=(1.0, 2.0, 3.0)),
    Odd(
        vec=(0.0, 0.0, 0.0),
        pair=(3, "x"),
        maybe=2.5,
        either="s",
        table={"k": 3},
        grid=[[1.0], [2.0, 3.0]],
        blobs=[b"\x00\x01"],
        blob=b"\xff",
        mode="b",
        level=3,
    ),
]
BAD = [
    {"vec": [1.0, 2.0]},  # tuple too short
    {"vec": [1.0, 2.0, 3.0, 4.0]},
    {"vec": [1.0, "x", 3.0]},
    {"vec": [1, 2, 3], "maybe": "no"},
    {"vec": [1, 2, 3], "either": 1.5},
    {"vec": [1, 2, 3], "table": {"k": "v"}},
    {"vec": [1, 2, 3], "grid": [[1.0, "x"]]},
    {"vec": [1, 2, 3], "blobs": [3]},
    {"vec": [1, 2, 3], "mode": "c"},
    {"vec": [1, 2, 3], "level": 4},
    {"vec": [1, 2, 3], "pair": [1, 2]},
    {"stamp_ns": -1, "vec": [1, 2, 3]},
]


def test_foxglove_schema_validates_exactly_what_the_type_schema_validates():
    original = jsonschema.Draft202012Validator(json_schema(Odd))
    declared = foxglove_schema(json_schema(Odd))
    foxglove_parse(declared)
    readable = jsonschema.Draft202012Validator(validation_schema(declared))
    for msg in GOOD:
        doc = json.loads(encode(msg))
        assert original.is_valid(doc) and readable.is_valid(doc), doc
    for doc in BAD:
        assert not original.is_valid(doc), doc
        assert not readable.is_valid(doc), doc
    props = readable.schema["properties"]
    assert props["vec"] == {
        "type": "array",
        "minItems": 3,
        "maxItems": 3,
        "items": {"type": "number"},
    }
    assert props["mode"]["type"] == "string" and props["level"]["type"] == "integer"
    assert props["blob"]["contentEncoding"] == "base64" and props["table"]["properties"] == {}
    # a nullable field is readable (marked nullable; validation_schema restores the null)
    assert declared["properties"]["maybe"] == {"type": "number", "default": None, "nullable": True}
    hidden = declared["allOf"][-1]["properties"]
    assert set(hidden) == {"pair", "either", "grid", "blobs"}


class Node(msgspec.Struct):
    children: list[Node] = []


def test_recursive_types_are_refused_with_a_reason():
    with pytest.raises(ValueError, match="recursive"):
        foxglove_schema({"type": "object", **msgspec.json.schema(Node)})


def test_catalog_specs_for_known_unknown_and_non_json_samples():
    cat = ChannelCatalog()
    known = cat.spec("seapick/rov1/vehicle/telemetry", "application/json;seapick.VehicleTelemetry")
    assert (known.message_encoding, known.schema_encoding, known.status) == (
        "json",
        "jsonschema",
        "known",
    )
    assert known.schema_data == schema_bytes(VehicleTelemetry)
    unknown = cat.spec("seapick/rov1/x", "application/json;blue.Thing")
    assert (
        unknown.status == "unknown_schema" and json.loads(unknown.schema_data)["type"] == "object"
    )
    bare = cat.spec("seapick/rov1/y", "application/json")
    assert bare.schema_name == "json" and bare.status == "unknown_schema"
    cdr = cat.spec("seapick/rov1/v", "application/cdr;foxglove.CompressedVideo")
    assert (cdr.message_encoding, cdr.schema_encoding, cdr.status) == ("cdr", "", "not_json")
    raw = cat.spec("seapick/rov1/z", "zenoh/bytes")
    assert raw.message_encoding == "zenoh/bytes" and raw.metadata["zenoh_encoding"] == "zenoh/bytes"
    assert cat.spec("seapick/rov1/x", "application/json;blue.Thing") is unknown  # cached


def test_stamps_of_seapick_and_foxglove_messages():
    t = Time.from_ns(1_700_000_000_123_456_789)
    assert probe_stamp(encode(VehicleTelemetry(stamp_ns=42)), 7).publish_time_ns == 42
    img = probe_stamp(
        encode(
            CompressedImage(timestamp=t, frame_id="c", data=b"x" * 1000, format="jpeg", sequence=9)
        ),
        7,
    )
    assert (img.publish_time_ns, img.sequence) == (t.to_ns(), 9)
    tf = FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=t,
                parent_frame_id="a",
                child_frame_id="b",
                translation=Vector3(0, 0, 0),
                rotation=Quaternion(0, 0, 0, 1),
            )
        ]
    )
    assert probe_stamp(encode(tf), 7).publish_time_ns == t.to_ns()
    scene = SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=t, frame_id="a", id="e", lifetime=Duration(0, 0), frame_locked=False
            )
        ]
    )
    assert probe_stamp(encode(scene), 7).publish_time_ns == t.to_ns()
    for payload in (b"not json", b"[1, 2]", b'{"stamp_ns": "x"}', b"{}", b'{"stamp_ns": 0}'):
        assert probe_stamp(payload, 7).publish_time_ns == 7, payload
