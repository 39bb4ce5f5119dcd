"""The pure parts of the video path: Annex B parsing and repair, source stamps, the hand-over
that drops only up to a keyframe."""

from __future__ import annotations

import pytest

from services.camera.flow import SourceClock, VideoGate
from shared.video.annexb import (
    NAL_IDR,
    NAL_PPS,
    NAL_SPS,
    BitstreamError,
    ParameterSets,
    is_keyframe,
    join,
    nal_units,
    to_annexb,
    types,
)
from tests.camera.media import make_h264

SPS, PPS = b"\x67\x42\xc0\x0d\xaa", b"\x68\xce\x3c\x80"
IDR, SLICE, AUD = b"\x65\x88\x84\x00\x00\x03", b"\x41\x9a\x02", b"\x09\xf0"


def test_nal_units_take_three_and_four_byte_start_codes():
    data = b"\x00\x00\x00\x01" + SPS + b"\x00\x00\x01" + PPS + b"\x00\x00\x00\x01" + IDR
    assert list(nal_units(data)) == [SPS, PPS, IDR]
    assert types(data) == [NAL_SPS, NAL_PPS, NAL_IDR] and is_keyframe(data)
    with pytest.raises(BitstreamError, match="no start code"):
        list(nal_units(b"\x65\x88"))


def test_length_prefixed_units_become_annex_b():
    mp4 = b"".join(len(u).to_bytes(4, "big") + u for u in (SPS, PPS, IDR))
    assert to_annexb(mp4, 4) == join([SPS, PPS, IDR])
    with pytest.raises(BitstreamError, match="runs past"):
        to_annexb(mp4[:-2], 4)


def test_a_keyframe_without_parameter_sets_gets_the_newest_ones():
    params = ParameterSets()
    first, key = params.ensure(join([AUD, SPS, PPS, IDR]))
    assert key and list(nal_units(first)) == [AUD, SPS, PPS, IDR]  # unchanged
    delta, key = params.ensure(join([SLICE]))
    assert not key and delta == join([SLICE])
    later, key = params.ensure(join([AUD, IDR]))
    assert key and list(nal_units(later)) == [AUD, SPS, PPS, IDR]


def test_avcc_extradata_gives_the_length_size_and_parameter_sets():
    avcc = bytes([1, 0x42, 0xC0, 0x0D, 0xFF, 0xE1]) + len(SPS).to_bytes(2, "big") + SPS
    avcc += bytes([1]) + len(PPS).to_bytes(2, "big") + PPS
    params = ParameterSets(avcc)
    assert params.length_size == 4 and params.extradata() == join([SPS, PPS])
    unit, key = params.ensure(params.annexb(len(IDR).to_bytes(4, "big") + IDR))
    assert key and list(nal_units(unit)) == [SPS, PPS, IDR]
    with pytest.raises(BitstreamError):
        ParameterSets(avcc[:9])


def test_the_encoder_puts_sps_pps_on_every_keyframe():
    units = make_h264(31, (64, 48), 30.0, gop=10)
    keys = [i for i, (_, key, _) in enumerate(units) if key]
    assert keys == [0, 10, 20, 30]
    for data, key, _ in units:
        assert (NAL_SPS in types(data) and NAL_PPS in types(data)) == key


def test_source_stamps_keep_the_source_spacing_and_resync():
    clock = SourceClock(resync_s=1.0)
    assert clock.stamp(None, 5_000) == 5_000
    t0 = 10**18
    assert clock.stamp(0, t0) == t0
    # arrivals jitter (later): stamps keep the source's 1/30 s
    assert clock.stamp(33_333_333, t0 + 50_000_000) == t0 + 33_333_333
    assert clock.stamp(66_666_666, t0 + 90_000_000) == t0 + 66_666_666
    # a frame sooner than the mapping says (the first came late): never a stamp in the future
    assert clock.stamp(100_000_000, t0 + 95_000_000) == t0 + 95_000_000
    assert clock.stamp(133_333_333, t0 + 140_000_000) == t0 + 128_333_333
    # the file starts again: anchored anew
    assert clock.stamp(0, t0 + 10**9) == t0 + 10**9
    # a frame more than resync_s after its stamp: anchored anew
    assert clock.stamp(10**8, t0 + 3 * 10**9) == t0 + 3 * 10**9
    assert clock.resyncs == 1


def test_the_video_gate_drops_only_up_to_the_next_keyframe():
    gate = VideoGate(limit=2)
    assert gate.admit(True) and gate.admit(False)
    assert not gate.admit(False)  # full
    gate.done(), gate.done()
    assert not gate.admit(False)  # room again, but the decoder needs a keyframe first
    assert gate.admit(True) and gate.admit(False)
    assert gate.dropped == 2
