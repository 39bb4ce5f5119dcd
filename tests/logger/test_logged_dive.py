"""A dive logged by a real logger process from real publishers (the ``logged_dive`` fixture),
then read back.

Acceptance: ``log info`` matches what was published (counts per topic); every message decodes
and validates against its channel's schema, the Foxglove ones also against Foxglove's own
published JSON schemas; channels, schemas, times, sequences, metadata and attachments are as
documented.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

from services.logger.logfile import DiveLog
from shared.messages import decode
from tests.components.messages import Tick
from tests.logger.conftest import foxglove_schema, log_info
from tests.logger.dive import RAW_KEY, UNKNOWN_KEY


def test_log_info_counts_match_what_was_published(logged_dive):
    info = log_info(logged_dive["folder"])
    topics = info["topics"]
    for key, n in logged_dive["counts"].items():
        assert key in topics, f"{key} not recorded"
        assert topics[key]["count"] == n, (key, topics[key]["count"], n)
    assert topics["seapick/rov1/camera/top/image"]["schema"] == "foxglove.CompressedImage"
    assert 15 < topics["seapick/rov1/vehicle/telemetry"]["rate_hz"] < 25
    # the pinger is another process: from its first logged tick on none may be missing. Its
    # very first samples can be lost before the logger: a new Zenoh client drops what it
    # publishes before it has heard of any subscriber (seen ~1 run in 4 with the tick 1 and the
    # pinger's first health both absent, before and after the logger changes of session 3)
    log = DiveLog([logged_dive["folder"]])
    ticks = [decode(m.data, Tick).n for m in log.messages({"seapick/rov1/pinger/ticks"})]
    assert len(ticks) > 50 and ticks[0] <= 3, ticks[:5]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), ticks[:5]
    assert info["files"][0]["indexed"] and not info["part_gaps"]
    kinds = [e["message"]["kind"] for e in info["events"]]
    assert kinds == logged_dive["events"] and "pick_attempt" in kinds  # mission events, in order


def test_every_message_validates_against_its_channel_schema_and_foxglove_schemas(logged_dive):
    info = log_info(logged_dive["folder"], validate=True)
    bad = {k: (t["invalid"], t["first_invalid"]) for k, t in info["topics"].items() if t["invalid"]}
    assert not bad
    # independently: Foxglove's published schemas (@foxglove/schemas) for the well-known types
    validators: dict[str, jsonschema.Draft7Validator] = {}
    checked: Counter[str] = Counter()
    for m in DiveLog([logged_dive["folder"]]).messages():
        name = m.channel.schema_name
        if not name.startswith("foxglove.") or m.channel.message_encoding != "json":
            continue
        v = validators.get(name) or validators.setdefault(
            name, jsonschema.Draft7Validator(foxglove_schema(name))
        )
        errors = list(v.iter_errors(json.loads(m.data)))
        assert not errors, (m.channel.topic, errors[0].message)
        checked[name] += 1
    assert set(checked) == {
        "foxglove.CompressedImage",
        "foxglove.CameraCalibration",
        "foxglove.FrameTransforms",
        "foxglove.SceneUpdate",
        "foxglove.Log",
    }


def test_channels_schemas_times_sequences_and_chunks(logged_dive):
    path = next(logged_dive["folder"].glob("*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        for topic, ch in channels.items():
            assert topic.startswith("seapick/rov1/")
            if topic.endswith(RAW_KEY):
                assert ch.message_encoding == "cdr" and ch.schema_id == 0
                assert ch.metadata["zenoh_encoding"] == "application/cdr;foxglove.CompressedVideo"
                continue
            assert ch.message_encoding == "json"
            schema = schemas[ch.schema_id]
            assert schema.encoding == "jsonschema"
            assert ch.metadata["zenoh_encoding"] == f"application/json;{schema.name}"
            body = json.loads(schema.data)
            assert body["type"] == "object" and "$ref" not in schema.data.decode()
        assert schemas[channels[f"seapick/rov1/{UNKNOWN_KEY}"].schema_id].name == "other.Thing"
        assert (
            schemas[channels["seapick/rov1/vehicle/mavlink"].schema_id].name
            == "seapick.MavlinkPacket"
        )
        sequences: dict[str, list[int]] = defaultdict(list)
        for _schema, ch, msg in reader.iter_messages(log_time_order=False):
            sequences[ch.topic].append(msg.sequence)
            doc = json.loads(msg.data) if ch.message_encoding == "json" else None
            if ch.topic.endswith("vehicle/telemetry"):
                assert msg.publish_time == doc["stamp_ns"]  # publish_time = the message stamp
                assert 0 <= msg.log_time - msg.publish_time < 2_000_000_000  # log_time = received
            if ch.topic.endswith("camera/top/image"):
                assert (
                    msg.publish_time == doc["timestamp"]["sec"] * 10**9 + doc["timestamp"]["nsec"]
                )
        for topic, seqs in sequences.items():
            assert sorted(seqs) == list(range(1, len(seqs) + 1)), topic


def test_metadata_and_attachments(logged_dive):
    path = next(logged_dive["folder"].glob("*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a for a in reader.iter_attachments()}
    dive = meta["seapick.dive"]
    assert dive["dive_id"] == logged_dive["folder"].name and dive["vehicle"] == "rov1"
    assert dive["software_version"] and dive["launch_file"] == str(logged_dive["launch"])
    assert dive["part"] == "1" and dive["trigger"] == "always"
    assert meta["seapick.calibration"]["format"] == "seapick.calibration/1"
    assert len(meta["seapick.calibration"]["sha256"]) == 64
    assert meta["seapick.part_end"]["reason"] == "dive ended"
    assert attachments["launch/dive.toml"].data == logged_dive["launch"].read_bytes()
    assert attachments["launch/dive.toml"].media_type == "application/toml"
    assert attachments["notes.txt"].data == b"trial 7, bay 2\n"
    assert any(n.startswith("calibration/") for n in attachments)
    record = json.loads((logged_dive["folder"] / "dive.json").read_text())
    assert not record["open"] and record["parts"][0]["closed"]
    assert not (logged_dive["folder"].parent / "ACTIVE-rov1.json").exists()


def test_status_and_health_report_what_the_logger_does(logged_dive):
    status = logged_dive["status"]
    assert status.recording and status.dive_id == logged_dive["folder"].name and status.part == 1
    assert status.dropped == 0 and status.messages > sum(logged_dive["counts"].values()) * 0.9
    assert Path(status.path).parent == logged_dive["folder"]
    h = logged_dive["healths"][-1]
    assert h.counters["dropped"] == 0 and h.counters["received"] >= h.counters["written"] > 0
    # other.Thing and the pinger's seapick_test.Tick (a test type outside shared.messages)
    assert h.counters["channels.unknown_schema"] == 2 and h.counters["channels.not_json"] == 1
    assert h.state == "ok", h.last_error
