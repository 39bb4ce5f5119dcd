"""The recorder on its own (no Zenoh): parts split by size and time, the queue's bound, write
errors, pre-roll, resuming a dive a killed logger left open, and what health says."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from mcap.reader import make_reader

from services.logger.divefiles import NS, PartSettings
from services.logger.logfile import DiveLog
from services.logger.recorder import Recorder, RecorderSettings, RecorderStatus
from services.logger.service import update_health
from shared.messages import CompressedImage, Health, Time, encode, encoding_of
from shared.runtime import Health as HealthState
from tests.foundation.stack import wait_for

KEY = "seapick/rov1/camera/top/image"
ENC = encoding_of(CompressedImage)


def image(n: int, size: int = 10_000) -> bytes:
    return encode(
        CompressedImage(
            timestamp=Time.from_ns(time.time_ns()),
            frame_id="c",
            data=os.urandom(size),
            format="jpeg",
            sequence=n,
        )
    )


def settings(tmp_path: Path, **kw) -> RecorderSettings:
    base = dict(
        directory=tmp_path / "logs",
        vehicle="rov1",
        flush_interval_s=0.05,
        pre_roll_s=0.0,
        resume_window_s=60.0,
    )
    base.update(kw)
    return RecorderSettings(**base)


def run_recorder(
    s: RecorderSettings,
    samples: int,
    period_s: float = 0.0,
    size: int = 10_000,
    end_dive: bool = True,
) -> Recorder:
    r = Recorder(s)
    r.start()
    for n in range(samples):
        r.on_sample(KEY, ENC, image(n, size))
        if period_s:
            time.sleep(period_s)
    wait_for(lambda: r.status().messages >= samples or r.status().write_error, 10, what="written")
    r.stop(end_dive=end_dive, timeout_s=5)
    return r


def parts(tmp_path: Path) -> list[Path]:
    (folder,) = [p for p in (tmp_path / "logs").iterdir() if p.is_dir()]
    return sorted(folder.glob("*.mcap"))


def test_parts_split_by_size_and_sequences_run_on_across_them(tmp_path):
    s = settings(tmp_path, part=PartSettings(chunk_size=64 << 10, split_size_bytes=300_000))
    run_recorder(s, 150, period_s=0.002)
    files = parts(tmp_path)
    assert len(files) >= 3
    seqs = []
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh)
            assert reader.get_summary().chunk_indexes  # every part is closed and indexed
            seqs += [m.sequence for _s, _c, m in reader.iter_messages()]
            assert {m.name for m in reader.iter_metadata()} >= {"seapick.dive", "seapick.part_end"}
    assert seqs == list(range(1, 151))
    record = json.loads((files[0].parent / "dive.json").read_text())
    assert [p["part"] for p in record["parts"]] == list(range(1, len(files) + 1))
    assert all(p["closed"] for p in record["parts"]) and not record["open"]


def test_parts_split_by_time(tmp_path):
    s = settings(tmp_path, part=PartSettings(split_time_ns=int(0.3 * NS)))
    run_recorder(s, 60, period_s=0.02)
    files = parts(tmp_path)
    assert 3 <= len(files) <= 6
    assert sum(1 for _ in DiveLog(files).messages()) == 60


def test_a_full_queue_drops_and_counts_never_blocks(tmp_path):
    r = Recorder(settings(tmp_path, queue_bytes=200_000))
    t0 = time.perf_counter()
    for n in range(100):  # the writer is not running: nothing drains the queue
        r.on_sample(KEY, ENC, image(n))
    assert time.perf_counter() - t0 < 1.0
    status = r.status()
    assert status.dropped_queue > 50 and status.received == 100 - status.dropped_queue
    assert status.queue_fill > 0.9
    r.start()
    wait_for(lambda: r.status().messages == status.received, 10, what="the queue drained")
    r.stop()
    assert sum(1 for _ in DiveLog(parts(tmp_path)).messages()) == status.received


def test_write_errors_are_reported_counted_and_never_crash(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    r = Recorder(settings(tmp_path, directory=blocker / "logs", retry_s=0.1))
    r.start()
    for n in range(20):
        r.on_sample(KEY, ENC, image(n))
    wait_for(lambda: r.status().dropped_write == 20, 5, what="drops counted")
    status = r.status()
    assert "NotADirectoryError" in status.write_error and r.alive()
    r.stop()
    h = HealthState("logger")
    update_health(h, status, 0, [])
    assert h.state == "error" and "cannot write the dive log" in h.last_error


def test_health_says_when_the_disk_cannot_keep_up():
    h = HealthState("logger")
    update_health(h, RecorderStatus(recording=True, dropped_queue=7, queue_fill=1.0), 7, [])
    assert h.state == "degraded" and "disk cannot keep up: dropped 7" in h.last_error
    assert h.counters["dropped.queue_full"] == 7
    update_health(h, RecorderStatus(recording=True, dropped_queue=7), 0, [])
    assert h.state == "ok"  # no new drops: recovered (the count stays)
    update_health(h, RecorderStatus(), 0, ["calibration /x: No such file"])
    assert h.state == "degraded" and "/x" in h.last_error


def test_pre_roll_keeps_the_seconds_before_a_start(tmp_path):
    r = Recorder(settings(tmp_path, trigger="command", pre_roll_s=0.3))
    r.start()
    for n in range(10):
        r.on_sample(KEY, ENC, image(n, 100))
    time.sleep(0.6)
    for n in range(10, 15):
        r.on_sample(KEY, ENC, image(n, 100))
    time.sleep(0.1)
    status = r.request("start", note="by hand")
    assert status.recording and status.dive_id
    r.on_sample(KEY, ENC, image(15, 100))
    time.sleep(0.2)
    r.stop()
    seqs = [json.loads(m.data)["sequence"] for m in DiveLog(parts(tmp_path)).messages()]
    assert seqs == list(range(10, 16))
    with open(parts(tmp_path)[0], "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    assert (
        meta["seapick.dive"]["note"] == "by hand" and meta["seapick.dive"]["trigger"] == "command"
    )


def test_a_restarted_recorder_resumes_the_open_dive_in_a_new_part(tmp_path):
    first = run_recorder(settings(tmp_path), 5, end_dive=False)  # as if it had died
    dive = first.status().dive_id
    assert (tmp_path / "logs" / "ACTIVE-rov1.json").exists()
    second = run_recorder(settings(tmp_path), 5)
    assert second.status().dive_id == "" and len(parts(tmp_path)) == 2
    assert [p.name for p in parts(tmp_path)] == [f"{dive}_001.mcap", f"{dive}_002.mcap"]
    with open(parts(tmp_path)[1], "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    assert meta["seapick.dive"]["resumed"] == "true"
    assert [m.sequence for m in DiveLog(parts(tmp_path)).messages()] == list(range(1, 6)) * 2


def test_a_stale_open_dive_is_closed_as_interrupted_and_a_new_dive_starts(tmp_path):
    run_recorder(settings(tmp_path), 3, end_dive=False)
    active = tmp_path / "logs" / "ACTIVE-rov1.json"
    old = json.loads(active.read_text())["dive_id"]
    os.utime(active, (time.time() - 600, time.time() - 600))
    time.sleep(1.1)  # dive ids have a one-second resolution
    run_recorder(settings(tmp_path, resume_window_s=120.0), 3)
    folders = sorted(p.name for p in (tmp_path / "logs").iterdir() if p.is_dir())
    assert len(folders) == 2 and old in folders
    record = json.loads((tmp_path / "logs" / old / "dive.json").read_text())
    assert record["interrupted"] and not record["open"]


def test_payloads_are_written_byte_for_byte(tmp_path):
    r = Recorder(settings(tmp_path))
    r.start()
    payloads = [image(n, 500) for n in range(5)] + [b'{"stamp_ns": 5, "weird": [1e308]}']
    for p in payloads:
        r.on_sample(KEY, ENC, p)
    h = encode(Health(stamp_ns=1, service="x", state="ok"))
    r.on_sample("seapick/rov1/x/health", encoding_of(Health), h)
    wait_for(lambda: r.status().messages == 7, 5, what="written")
    r.stop()
    got = [m.data for m in DiveLog(parts(tmp_path)).messages()]
    assert sorted(got) == sorted([*payloads, h])


def test_a_split_with_nothing_after_it_leaves_no_empty_part(tmp_path):
    r = Recorder(settings(tmp_path))
    r.start()
    for n in range(3):
        r.on_sample(KEY, ENC, image(n, 100))
    wait_for(lambda: r.status().messages == 3, 5, what="written")
    assert r.request("split").part == 2
    r.stop()
    files = parts(tmp_path)
    assert [f.name[-9:] for f in files] == ["_001.mcap"]
    record = json.loads((files[0].parent / "dive.json").read_text())
    assert [p["part"] for p in record["parts"]] == [1]


def test_a_dive_another_live_logger_writes_is_left_alone(tmp_path):
    import subprocess

    run_recorder(settings(tmp_path), 2, end_dive=False)
    active = tmp_path / "logs" / "ACTIVE-rov1.json"
    other = subprocess.Popen(["sleep", "30"])
    try:
        doc = json.loads(active.read_text())
        active.write_text(json.dumps({**doc, "pid": other.pid}))
        r = Recorder(settings(tmp_path, retry_s=60))
        r.start()
        r.on_sample(KEY, ENC, image(0, 100))
        wait_for(lambda: r.status().write_error, 5, what="the refusal")
        assert f"being written by pid {other.pid}" in r.status().write_error
        r.stop()
    finally:
        other.kill()
        other.wait()
    assert len(parts(tmp_path)) == 1  # nothing written into the other logger's dive
