"""When dives start and stop, with a real logger process: arming, the dive command, bad config."""

from __future__ import annotations

import json
import time

from services.logger.logfile import DiveLog
from shared.messages import CommandError, DiveRequest, VehicleTelemetry, decode
from shared.topics import topic
from tests.logger.conftest import StatusWatch, dive_folders, log_info
from tests.logger.dive import TELEMETRY

DIVE = topic("logger/dive")


def test_armed_trigger_makes_one_file_set_per_dive_with_pre_roll(
    bus_factory, logger_factory, tmp_path
):
    bus = bus_factory("vehicle")
    watch = StatusWatch(bus)
    logger = logger_factory(trigger="armed", stop_delay_s=0.3, pre_roll_s=0.3)
    watch.wait(lambda s: not s.recording, what="the logger up, waiting for arming")
    time.sleep(0.3)
    sent = []

    def telemetry(armed: bool, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = VehicleTelemetry(stamp_ns=time.time_ns(), armed=armed, depth_m=1.0)
            bus.publish(TELEMETRY, msg)
            sent.append(msg)
            time.sleep(0.05)

    telemetry(False, 0.6)
    telemetry(True, 1.2)
    watch.wait(lambda s: s.recording, what="recording after arming")
    telemetry(False, 1.0)
    telemetry(True, 1.1)  # dive ids have a one-second resolution
    telemetry(False, 1.0)
    watch.wait(lambda s: not s.recording, what="stopped after disarming")
    logger.stop()
    folders = dive_folders(tmp_path / "logs")
    assert len(folders) == 2
    for folder in folders:
        msgs = [
            json.loads(m.data)
            for m in DiveLog([folder]).messages({"seapick/rov1/vehicle/telemetry"})
        ]
        armed = [m["armed"] for m in msgs]
        first_armed = armed.index(True)
        assert 3 <= first_armed <= 8  # ~0.3 s of pre-roll at 20 Hz before the arming
        last_armed = len(armed) - 1 - armed[::-1].index(True)
        assert 3 <= len(armed) - 1 - last_armed <= 10  # the dive ends ~0.3 s after disarming
        assert not any(not a for a in armed[first_armed : last_armed + 1])
        record = json.loads((folder / "dive.json").read_text())
        assert record["trigger"] == "armed" and not record["open"]


def test_dive_command_starts_splits_and_stops(bus_factory, logger_factory, tmp_path):
    bus = bus_factory("pilot")
    watch = StatusWatch(bus)
    logger_factory(trigger="command")
    watch.wait(lambda s: not s.recording, what="the logger up")
    reply = bus.request(DIVE, DiveRequest(action="start", note="survey A"), timeout=5)
    assert reply.recording and reply.part == 1 and reply.path.endswith("_001.mcap")
    time.sleep(0.5)
    reply2 = bus.request(DIVE, DiveRequest(action="split"), timeout=5)
    assert reply2.dive_id == reply.dive_id and reply2.part == 2
    time.sleep(1.2)  # an empty part would be dropped: let health and status land in it
    stopped = bus.request(DIVE, DiveRequest(action="stop"), timeout=5)
    assert not stopped.recording
    # what a foreign client may send: refused with the reason, nothing starts
    asked = time.time_ns()
    replies = list(bus.session.get(bus.key(DIVE), payload=b'{"action": "pause"}', timeout=5))
    err = decode(replies[0].err.payload.to_bytes(), CommandError)
    assert err.code == "invalid" and "action" in err.reason
    assert not watch.wait(lambda s: s.stamp_ns > asked + 200_000_000).recording
    (folder,) = dive_folders(tmp_path / "logs")
    info = log_info(folder)
    assert [f["indexed"] for f in info["files"]] == [True, True]
    dive = next(
        d
        for _f, n, d in ((m["file"], m["name"], m["data"]) for m in info["metadata"])
        if n == "seapick.dive"
    )
    assert dive["note"] == "survey A"
    assert json.loads((folder / "dive.json").read_text())["notes"] == ["survey A"]


def test_a_field_trigger_without_its_field_fails_with_a_clear_error(logger_factory):
    logger = logger_factory(trigger="field")
    logger.proc.wait(20)
    out = logger.stop()
    assert logger.proc.returncode == 1
    assert "trigger_key and trigger_field" in out
