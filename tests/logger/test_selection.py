"""Topic globs, key remapping and time windows (pure)."""

import pytest

from services.logger.selection import Remap, matches, parse_time, remap, select, time_window

S = 1_000_000_000
TOPICS = [
    "seapick/rov1/vehicle/telemetry",
    "seapick/rov1/camera/top/image",
    "seapick/rov1/camera/side/image",
    "seapick/rov1/sim/clock",
    "blueos/vehicle/1/mavlink",
]


def test_globs_match_full_or_relative_keys():
    assert select(TOPICS, ["vehicle/*"]) == {"seapick/rov1/vehicle/telemetry"}
    assert select(TOPICS, ["camera/*/image"]) == {TOPICS[1], TOPICS[2]}
    assert select(TOPICS, ["seapick/*/camera/**"]) == {TOPICS[1], TOPICS[2]}
    assert select(TOPICS, ["camera/*"]) == set()  # * stays inside one segment
    assert select(TOPICS, [], ["camera/**", "sim/*"]) == {TOPICS[0], TOPICS[4]}
    assert select(TOPICS, ["blueos/**"]) == {TOPICS[4]}
    assert matches("seapick/rov1/a/b", ["a/?"])


def test_remap_prefixes_on_segment_boundaries():
    rules = [
        Remap.parse("seapick/rov1/camera=seapick/replay/cam"),
        Remap.parse("seapick/rov1=seapick/rov9"),
    ]
    assert remap("seapick/rov1/camera/top/image", rules) == "seapick/replay/cam/top/image"
    assert remap("seapick/rov1/vehicle/telemetry", rules) == "seapick/rov9/vehicle/telemetry"
    assert remap("seapick/rov10/x", rules) == "seapick/rov10/x"  # not under seapick/rov1/
    assert remap("seapick/rov1", rules) == "seapick/rov9"
    for bad in ("nothing", "=x", "a=", "seapick/*=x", "a=b/**", "a=b c"):
        with pytest.raises(ValueError, match="bad remap"):
            Remap.parse(bad)


def test_times_relative_absolute_and_iso():
    start = 1_734_000_000 * S
    assert parse_time("0", start) == start and parse_time("1.5", start) == start + 1_500_000_000
    assert parse_time("1734000100.25", start) == 1_734_000_100_250_000_000
    assert parse_time("2024-12-12T10:40:00Z", start) == 1_733_999_000 * S + 1_000 * S
    assert parse_time("2024-12-12T10:40:00", start) == parse_time(
        "2024-12-12T10:40:00+00:00", start
    )
    for bad in ("soon", "-3", "nan", "inf"):
        with pytest.raises(ValueError, match="bad time"):
            parse_time(bad, start)


def test_windows_are_checked_against_each_other_and_the_log():
    start, end = 100 * S, 200 * S
    assert time_window(None, None, start, end) == (start, end + 1)
    assert time_window("10", "20", start, end) == (110 * S, 120 * S)
    with pytest.raises(ValueError, match="not after the start"):
        time_window("20", "10", start, end)
    with pytest.raises(ValueError, match="outside the log"):
        time_window("500", None, start, end)
