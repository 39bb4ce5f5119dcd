"""Every logged message type's declared (Foxglove-readable) schema against real messages of it,
and the foxglove.* types against Foxglove's official schemas (tests/data/foxglove-schemas)."""

from __future__ import annotations

import json
from typing import Any

import jsonschema
import pytest

from services.logger.channels import inline_refs, schema_bytes, validation_schema
from shared.messages import decode, encode, json_schema, registry
from tests.logger.conftest import FOXGLOVE_SCHEMAS, foxglove_schema
from tests.logger.test_channels import foxglove_parse

OFFICIAL = sorted(p.stem for p in FOXGLOVE_SCHEMAS.glob("foxglove.*.json"))
# where seapick's foxglove.* types differ from the official ones, on purpose
# the camera's frame counter
EXTRA_FIELDS = {"foxglove.CompressedImage": {"sequence"}, "foxglove.CompressedVideo": {"sequence"}}
# primitive lists seapick never fills (always []): typed as plain objects
UNUSED = {"arrows", "cylinders", "triangles", "models"}


def example(schema: dict[str, Any], fill: bool) -> Any:
    """A document valid under a (refs inlined) msgspec schema: required fields only, nullable
    ones left out (``fill=False``), or every field with a value and non-empty containers."""
    if "anyOf" in schema:
        options = [o for o in schema["anyOf"] if o != {"type": "null"}]
        if not fill and len(options) < len(schema["anyOf"]):
            return None
        return example(options[0], fill)
    if "enum" in schema:
        return schema["enum"][-1 if fill else 0]
    kind = schema.get("type")
    if kind == "object":
        props = schema.get("properties", {})
        names = props if fill else schema.get("required", [])
        out = {n: example(props[n], fill) for n in names}
        extra = schema.get("additionalProperties")
        if fill and not props and isinstance(extra, dict):
            out["k"] = example(extra, fill)
        return out
    if kind == "array":
        if "prefixItems" in schema:
            return [example(p, fill) for p in schema["prefixItems"]]
        free = schema["items"].get("type") == "object" and "properties" not in schema["items"]
        n = max(schema.get("minItems", 0), 2 if fill and not free else 0)  # list[dict]: []
        n = min(n, schema.get("maxItems", n))
        return [example(schema["items"], fill) for _ in range(n)]
    if kind == "string":
        if schema.get("contentEncoding") == "base64":
            return "AAEC"
        if schema.get("format") == "date-time":
            return "2024-05-01T12:00:00Z"
        return "x" * max(schema.get("minLength", 0), 1)
    if kind in ("integer", "number"):
        lo = schema.get("minimum", schema.get("exclusiveMinimum", -1 if fill else 0))
        hi = schema.get("maximum", schema.get("exclusiveMaximum", lo + 2))
        if kind == "number":
            return (lo + hi) / 2
        return lo if "minimum" in schema else min(lo + 1, schema.get("maximum", lo + 1))
    if kind == "boolean":
        return fill
    raise AssertionError(f"no example for {schema}")


def messages(msg_type: type) -> list[bytes]:
    """Two real messages of a type (decoded and re-encoded by the codec): one with the defaults
    (nullable fields null), one with every field set."""
    exact = inline_refs(json_schema(msg_type))
    out = []
    for fill in (False, True):
        doc = example(exact, fill)
        out.append(encode(decode(json.dumps(doc).encode(), msg_type)))
    return out


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_type_schema_validates_real_messages_of_it_and_foxglove_reads_it(name):
    msg_type = registry()[name]
    declared = json.loads(schema_bytes(msg_type))
    foxglove_parse(declared)  # Foxglove reads the channel: no anyOf/null property left
    assert "anyOf" not in json.dumps(declared["properties"])  # every nullable field visible
    jsonschema.Draft202012Validator.check_schema(declared)
    validator = jsonschema.Draft202012Validator(validation_schema(declared))
    exact = jsonschema.Draft202012Validator(json_schema(msg_type))
    defaults, full = messages(msg_type)
    for data in (defaults, full):
        doc = json.loads(data)
        assert exact.is_valid(doc), next(exact.iter_errors(doc)).message
        assert validator.is_valid(doc), (data, next(validator.iter_errors(doc)).message)
    if json_schema(msg_type).get("additionalProperties") is False:  # still refused
        assert not validator.is_valid({**json.loads(full), "not_a_field": 1})
    # with every field set (no null) the declared schema validates as is, no conversion
    plain = jsonschema.Draft202012Validator(declared)
    assert plain.is_valid(json.loads(full)), next(plain.iter_errors(json.loads(full))).message


def test_nullable_fields_are_readable_and_still_refuse_a_wrong_type():
    from shared.messages import VehicleTelemetry

    declared = json.loads(schema_bytes(VehicleTelemetry))
    depth = declared["properties"]["depth_m"]
    assert depth["type"] == "number" and depth["nullable"] is True
    assert "depth_m" not in declared.get("required", [])
    v = jsonschema.Draft202012Validator(validation_schema(declared))
    assert v.is_valid({"depth_m": None}) and v.is_valid({"depth_m": 3.5})
    assert not v.is_valid({"depth_m": "deep"}) and not v.is_valid({"position_ned_m": [1, 2]})


@pytest.mark.parametrize("name", OFFICIAL)
def test_foxglove_types_match_the_official_schemas_field_for_field(name):
    official = foxglove_schema(name)
    declared = json.loads(schema_bytes(registry()[name]))
    same_fields(declared, official, name, EXTRA_FIELDS.get(name, set()))
    validator = jsonschema.Draft7Validator(official)
    for data in messages(registry()[name]):
        doc = json.loads(data)
        errors = list(validator.iter_errors(doc))
        assert not errors, (name, errors[0].message, doc)


def same_fields(ours: dict, theirs: dict, where: str, extra: set[str] = frozenset()) -> None:
    """The same property names (but ``extra`` of ours) with the same JSON types, all the way
    down."""
    if "properties" not in theirs:
        return
    assert set(ours["properties"]) - extra == set(theirs["properties"]), where
    for field, spec in theirs["properties"].items():
        mine, at = ours["properties"][field], f"{where}.{field}"
        if field in UNUSED and mine["items"] == {"type": "object", "properties": {}}:
            continue
        kind = spec.get("type")
        if kind is None:  # an enum as oneOf of consts: an integer for us
            assert mine["type"] == "integer", at
            continue
        assert mine["type"] == kind or {mine["type"], kind} == {"integer", "number"}, at
        if kind == "object":
            same_fields(mine, spec, at)
        elif kind == "array":
            same_fields(mine["items"], spec["items"], at + "[]")
