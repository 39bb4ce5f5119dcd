"""The serial protocol (pure): framing, CRC, resynchronisation, payload codecs."""

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.messages.arm import (
    CHANNELS,
    MAX_PAYLOAD,
    START,
    DriverStats,
    Fault,
    FrameParser,
    HelloAck,
    MsgType,
    Nak,
    NakReason,
    ProtocolError,
    Readback,
    Status,
    crc16,
    decode_hello,
    decode_setpoints,
    encode_frame,
    encode_hello,
    encode_setpoints,
    flag_names,
)

pressures = st.lists(st.integers(0, 50_000).map(lambda c: c * 10.0), min_size=1, max_size=CHANNELS)


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1


def test_frame_layout_matches_the_document():
    frame = encode_frame(MsgType.SETPOINTS, 7, encode_setpoints([1000.0, 500e3]))
    assert frame[0] == START and frame[1] == 4 and frame[2] == 0x02 and frame[3] == 7
    assert struct.unpack("<HH", frame[4:8]) == (100, 50000)
    assert struct.unpack("<H", frame[-2:])[0] == crc16(frame[1:-2])
    assert len(frame) == 4 + 6


@settings(max_examples=60, deadline=None)
@given(st.lists(pressures, min_size=1, max_size=8), st.binary(max_size=40), st.data())
def test_frames_survive_garbage_and_arbitrary_splits(batches, garbage, data):
    frames = [
        encode_frame(MsgType.SETPOINTS, i, encode_setpoints(p)) for i, p in enumerate(batches)
    ]
    stream = garbage.replace(bytes([START]), b"") + b"".join(frames)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    parser, got = FrameParser(), []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        got += parser.feed(stream[a:b])
    assert [
        decode_setpoints(f.payload)[: len(p)] for f, p in zip(got, batches, strict=True)
    ] == batches
    assert parser.frames_ok == len(batches) and parser.rejected == 0


@settings(max_examples=80, deadline=None)
@given(pressures, st.integers(0, 255), st.integers(0, 7))
def test_a_flipped_bit_is_rejected_and_the_next_frame_recovered(p, index, bit):
    bad = bytearray(encode_frame(MsgType.SETPOINTS, 1, encode_setpoints(p)))
    i = 1 + index % (len(bad) - 1)  # any byte after the start byte
    bad[i] ^= 1 << bit
    good = encode_frame(MsgType.VENT, 2)
    parser = FrameParser()
    frames = parser.feed(bytes(bad) + good)
    assert [f.type for f in frames] == [MsgType.VENT]
    assert parser.rejected >= 1


def test_truncated_frame_then_valid_frame():
    full = encode_frame(MsgType.SETPOINTS, 1, encode_setpoints([100e3] * 4))
    parser = FrameParser()
    frames = parser.feed(full[:7] + encode_frame(MsgType.HELLO, 2, encode_hello()))
    assert [(f.type, f.seq) for f in frames] == [(MsgType.HELLO, 2)]
    assert parser.bad_crc == 1


def test_bad_length_is_counted():
    parser = FrameParser()
    frames = parser.feed(bytes([START, MAX_PAYLOAD + 1, 2, 0]) + encode_frame(MsgType.VENT, 3))
    assert [f.type for f in frames] == [MsgType.VENT]
    assert parser.bad_length == 1


def test_setpoint_payload_checks():
    assert decode_setpoints(encode_setpoints([1e3, 2e3])) == [1e3, 2e3] + [0.0] * 8
    with pytest.raises(ProtocolError, match="outside 0..500 kPa"):
        encode_setpoints([500.02e3])
    with pytest.raises(ProtocolError, match="1..10 channels"):
        encode_setpoints([0.0] * 11)
    with pytest.raises(ProtocolError) as exc:
        decode_setpoints(struct.pack("<2H", 100, 50001))
    assert exc.value.args[1] == NakReason.OUT_OF_RANGE
    for payload in (b"", b"\x01", bytes(22)):
        with pytest.raises(ProtocolError) as exc:
            decode_setpoints(payload)
        assert exc.value.args[1] == NakReason.BAD_PAYLOAD


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 0xFFFF),
    st.integers(0, 0xFFFF),
    st.integers(0, 255),
    st.lists(st.integers(0, 0xFFFF).map(lambda c: c * 10.0), min_size=CHANNELS, max_size=CHANNELS),
)
def test_readback_round_trip(status, faults, ack, values):
    rb = Readback(status, faults, ack, tuple(values))
    assert Readback.decode(rb.encode()) == rb


def test_other_payloads_round_trip_and_refuse_bad_sizes():
    ack = HelloAck((1, 0), (1, 2, 3), 10, 500e3, 500, 100)
    assert HelloAck.decode(ack.encode()) == ack
    stats = DriverStats(123456, 99, 3, 2, 1, 4)
    assert DriverStats.decode(stats.encode()) == stats
    assert Nak.decode(Nak(5, 2, 3).encode()) == Nak(5, 2, 3)
    assert decode_hello(encode_hello()) == (1, 0)
    for decode, size in (
        (HelloAck.decode, 3),
        (DriverStats.decode, 4),
        (Nak.decode, 2),
        (decode_hello, 1),
        (Readback.decode, 6),
    ):
        with pytest.raises(ProtocolError):
            decode(bytes(size))


def test_flag_names():
    assert flag_names(int(Status.ARMED | Status.WATCHDOG), int(Fault.SENSOR)) == [
        "ARMED",
        "WATCHDOG",
        "fault:SENSOR",
    ]
