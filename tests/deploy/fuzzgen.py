"""Fuzz payloads for a command's request type, from its msgspec schema (seeded numpy RNG).

``payloads(request_type, n, seed)`` yields ``Payload``s: raw bytes with the Zenoh encoding to
send them under and the category that made them. Categories mix garbage (random bytes,
truncated/garbled JSON, wrong top-level types, deep nesting), schema-aware breakage (missing,
extra and wrong-typed fields, huge and out-of-range numbers, NaN/inf text, wrong encodings) and
valid-looking requests with hostile values (limits, huge strings, control characters).

``expect_invalid`` is the oracle: the codec every service uses (shared.messages.decode) says
whether the bytes decode as the request type; a service must answer ``invalid`` exactly then.
Pure: no transport.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import msgspec.inspect as mi
import numpy as np

from shared.messages import DecodeError, decode, encoding_of

CATEGORIES = (
    "random_bytes",
    "garbled_json",
    "wrong_top_type",
    "wrong_field_type",
    "missing_fields",
    "extra_fields",
    "huge_numbers",
    "nan_inf_text",
    "out_of_range",
    "wrong_encoding",
    "hostile_valid",
    "valid",
    "deep_nesting",
    "empty",
)
HOSTILE_STRINGS = (
    "",
    " ",
    "\x00",
    "\x00\x01\x7f",
    "../../etc/passwd",
    "**",
    "seapick/*/vehicle/cmd/arm",
    "'; DROP TABLE dives; --",
    "\u202e\ufeff\U0001f41f",
    "%s%n%x",
    "\\u0000",
    "A" * 4096,
    "é" * 300,
    "\n\r\t",
)
HUGE_NUMBERS = (
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "18446744073709551616",
    "-9223372036854775809",
    "9" * 400,
    "1" + "0" * 5000,
    "0." + "0" * 400 + "1",
    "4.9e-324",
)
NAN_INF = ("NaN", "nan", "Infinity", "-Infinity", "inf", "-inf", '"NaN"', '"inf"', "null")
ENCODINGS = (
    "application/json;seapick.Nothing",
    "application/json;foxglove.CompressedImage",
    "text/plain",
    "application/octet-stream",
    "zenoh/bytes",
    "application/cbor",
    "",
)
WRONG_VALUES: tuple[Any, ...] = (None, True, 0, -1, 1.5, "x", [], {}, [1, 2], {"a": 1})


@dataclass(frozen=True, slots=True)
class Payload:
    category: str
    data: bytes
    encoding: str


def expect_invalid(data: bytes, request_type: type, encoding: str = "") -> bool:
    """True when the shared codec refuses ``data``, or its encoding names another schema (the
    service must answer ``invalid``)."""
    base, _, schema = encoding.partition(";")
    if schema and base == "application/json" and schema != request_type.__schema__:
        return True
    try:
        decode(data, request_type)
    except DecodeError:
        return True
    return False


def _strip(t: Any) -> Any:
    while isinstance(t, mi.Metadata):
        t = t.type
    return t


class Generator:
    """Payloads for one request type; every choice comes from the seeded RNG."""

    def __init__(self, request_type: type, seed: int) -> None:
        self.type = request_type
        self.info = mi.type_info(request_type)
        self.rng = np.random.default_rng(seed)
        self.encoding = encoding_of(request_type)

    # -- values ---------------------------------------------------------------------------
    def _pick(self, seq: Any) -> Any:
        return seq[int(self.rng.integers(len(seq)))]

    def _chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def _number(self, t: Any, hostile: bool) -> float:
        lo = t.ge if t.ge is not None else t.gt
        hi = t.le if t.le is not None else t.lt
        if hostile and self._chance(0.6):
            edges = [0, -0.0, 1e-12, -1.0, 1e9, -1e9, 1e30, 2**53 + 1]
            if lo is not None:
                edges += [lo, lo - 1e-9, lo - 1]
            if hi is not None:
                edges += [hi, hi + 1e-9, hi + 1]
            return self._pick(edges)
        lo = -1e3 if lo is None else lo
        hi = lo + 2e3 if hi is None else hi
        return float(self.rng.uniform(lo, hi)) if hi > lo else float(lo)

    def value(self, t: Any, hostile: bool) -> Any:
        """A value of type ``t``: within its bounds, or (``hostile``) at or past them."""
        t = _strip(t)
        if hostile and self._chance(0.1):
            return self._pick(WRONG_VALUES)
        if isinstance(t, mi.BoolType):
            return self._chance(0.5)
        if isinstance(t, mi.IntType):
            v = self._number(t, hostile)
            return int(v) if math.isfinite(v) else 0
        if isinstance(t, mi.FloatType):
            return self._number(t, hostile)
        if isinstance(t, mi.StrType):
            if hostile or self._chance(0.3):
                return self._pick(HOSTILE_STRINGS)
            n = int(self.rng.integers(t.min_length or 1, min(t.max_length or 12, 12) + 1))
            return "".join(chr(int(c)) for c in self.rng.integers(65, 91, n))
        if isinstance(t, mi.LiteralType):
            if hostile and self._chance(0.3):
                return self._pick(HOSTILE_STRINGS + (str(self._pick(t.values)).upper(),))
            return self._pick(t.values)
        if isinstance(t, mi.UnionType):
            return self.value(self._pick(t.types), hostile)
        if isinstance(t, mi.NoneType):
            return None
        if isinstance(t, mi.TupleType):
            items = [self.value(i, hostile) for i in t.item_types]
            if hostile and self._chance(0.2):
                items = items[:-1] if self._chance(0.5) else [*items, 0.0]
            return items
        if isinstance(t, (mi.ListType, mi.SetType, mi.FrozenSetType)):
            lo = t.min_length or 0
            hi = min(t.max_length if t.max_length is not None else 4, 6)
            n = int(self.rng.integers(lo, max(hi, lo) + 1))
            if hostile and self._chance(0.2):
                n = self._pick([0, lo - 1 if lo else 0, (t.max_length or 100) + 1])
            return [self.value(t.item_type, hostile) for _ in range(max(n, 0))]
        if isinstance(t, mi.DictType):
            return {str(i): self.value(t.value_type, hostile) for i in range(2)}
        return None

    def request(self, hostile: bool) -> dict[str, Any]:
        """A request object: every required field, some optional ones."""
        out: dict[str, Any] = {}
        for f in self.info.fields:
            if f.required or self._chance(0.5):
                out[f.encode_name] = self.value(f.type, hostile)
        return out

    # -- payloads -------------------------------------------------------------------------
    def _json(self, obj: Any) -> bytes:
        return json.dumps(obj, ensure_ascii=self._chance(0.5)).encode()

    def make(self, category: str) -> Payload:
        data = getattr(self, f"_{category}")()
        enc = self._pick(ENCODINGS) if category == "wrong_encoding" else self.encoding
        return Payload(category, data, enc)

    def _random_bytes(self) -> bytes:
        n = int(self._pick([1, 2, 8, 64, 512, 4096]))
        return self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()

    def _garbled_json(self) -> bytes:
        data = bytearray(self._json(self.request(hostile=self._chance(0.5))))
        how = int(self.rng.integers(4))
        if how == 0 and len(data) > 1:  # truncated
            return bytes(data[: int(self.rng.integers(1, len(data)))])
        if how == 1:  # flipped bytes
            for i in self.rng.integers(0, len(data), max(1, len(data) // 20)):
                data[int(i)] = int(self.rng.integers(256))
            return bytes(data)
        if how == 2:  # stray tokens
            pos = int(self.rng.integers(len(data) + 1))
            return (
                bytes(data[:pos])
                + self._pick([b",", b"}", b'"', b"\\", b"\xff\xfe"])
                + bytes(data[pos:])
            )
        return bytes(data) + self._pick([b"garbage", b"{}", b"\x00", b" ]"])

    def _wrong_top_type(self) -> bytes:
        return self._pick(
            [b"[]", b"null", b"true", b"0", b"-1", b'"arm"', b"[{}]", b"1e999", b"{}{}"]
        )

    def _wrong_field_type(self) -> bytes:
        obj = self.request(hostile=False)
        for f in self.info.fields:
            if self._chance(0.5) or not obj:
                obj[f.encode_name] = self._pick(WRONG_VALUES)
        return self._json(obj)

    def _missing_fields(self) -> bytes:
        obj = self.request(hostile=False)
        for name in list(obj):
            if self._chance(0.6):
                del obj[name]
        return self._json(obj)

    def _extra_fields(self) -> bytes:
        obj = self.request(hostile=False)
        for i in range(int(self.rng.integers(1, 5))):
            obj[self._pick(["x", "__proto__", "constructor", "armed", f"extra{i}", ""])] = (
                self.value(self._pick(self.info.fields).type, hostile=True)
            )
        return self._json(obj)

    def _numeric_text(self, tokens: tuple[str, ...]) -> bytes:
        obj = self.request(hostile=False)
        names = [f.encode_name for f in self.info.fields] or ["stamp_ns"]
        marked = {name: f"@@{i}@@" for i, name in enumerate(names) if self._chance(0.5) or i == 0}
        obj.update(marked)
        text = json.dumps(obj)
        for mark in marked.values():
            text = text.replace(f'"{mark}"', self._pick(tokens))
        return text.encode()

    def _huge_numbers(self) -> bytes:
        return self._numeric_text(HUGE_NUMBERS)

    def _nan_inf_text(self) -> bytes:
        return self._numeric_text(NAN_INF)

    def _out_of_range(self) -> bytes:
        return self._json(self.request(hostile=True))

    def _wrong_encoding(self) -> bytes:
        return self._json(self.request(hostile=self._chance(0.5)))

    def _hostile_valid(self) -> bytes:
        return self._json(self.request(hostile=True))

    def _valid(self) -> bytes:
        return self._json(self.request(hostile=False))

    def _deep_nesting(self) -> bytes:
        depth = int(self._pick([64, 1000, 20000]))
        opener, closer = self._pick([(b"[", b"]"), (b'{"a":', b"}")])
        first = self._pick([f.encode_name for f in self.info.fields] or ["x"])
        return b'{"' + first.encode() + b'":' + opener * depth + b"1" + closer * depth + b"}"

    def _empty(self) -> bytes:
        return self._pick([b"", b" ", b"{}", b"\n"])


def payloads(request_type: type, n: int, seed: int) -> Iterator[Payload]:
    """``n`` payloads for ``request_type``, cycling through every category."""
    gen = Generator(request_type, seed)
    for i in range(n):
        yield gen.make(CATEGORIES[i % len(CATEGORIES)])


def typed_hostile(request_type: type, n: int, seed: int) -> Iterator[Any]:
    """Request objects built without validation (msgspec constructors do not check bounds), as
    a careless client would send them through ``Bus.request``."""
    gen = Generator(request_type, seed)
    names = {f.encode_name: f.name for f in gen.info.fields}
    made = 0
    while made < n:
        obj = gen.request(hostile=True)
        try:  # the constructor takes any value: out-of-range and wrong types go out as they are
            msg = request_type(**{names[k]: v for k, v in obj.items()})
        except TypeError:
            continue
        made += 1
        yield msg
