import json

import jsonschema
import msgspec
import pytest

from shared import messages
from shared.messages import (
    CompressedImage,
    DecodeError,
    Health,
    Time,
    decode,
    encode,
    encoding_of,
    json_schema,
)


def test_every_type_round_trips_through_its_json_schema():
    reg = messages.registry()
    assert "seapick.Health" in reg and "foxglove.CompressedImage" in reg
    for name, cls in reg.items():
        schema = json_schema(cls)
        assert schema["type"] == "object", name
        assert schema["title"] == name
        jsonschema.Draft202012Validator.check_schema(schema)


def test_encoding_names_the_schema():
    assert encoding_of(Health) == "application/json;seapick.Health"
    assert encoding_of(CompressedImage) == "application/json;foxglove.CompressedImage"


def test_encoded_message_validates_against_generated_schema():
    img = CompressedImage(
        timestamp=Time.from_ns(1_500_000_000_123),
        frame_id="camera_top",
        data=b"\xff\xd8\xff",
        format="jpeg",
        sequence=3,
    )
    doc = json.loads(encode(img))
    jsonschema.validate(doc, json_schema(CompressedImage))
    assert doc["timestamp"] == {"sec": 1500, "nsec": 123}
    assert decode(encode(img), CompressedImage) == img
    assert img.stamp_ns == 1_500_000_000_123


@pytest.mark.parametrize(
    "payload, reason",
    [
        (b"not json", "malformed"),
        (b'{"service": 3, "state": "ok"}', "Expected `str`"),
        (b'{"service": "x", "state": "sleepy"}', "state"),
        (b'{"service": "x"}', "missing required field"),
        (b'{"service": "x", "state": "ok", "stamp_ns": -1}', ">= 0"),
    ],
)
def test_bad_payloads_are_refused_with_the_reason(payload, reason):
    with pytest.raises(DecodeError, match="seapick.Health") as info:
        decode(payload, Health)
    assert reason in str(info.value)


def test_nan_is_not_a_number_on_the_wire():
    # JSON has no NaN: msgspec writes null, and decoding a float field refuses it.
    class M(messages.Message):
        __schema__ = "seapick_test.M"
        depth_m: float

    data = encode(M(depth_m=float("nan")))
    with pytest.raises(DecodeError):
        decode(data, M)
    assert isinstance(msgspec.json.decode(data), dict)
