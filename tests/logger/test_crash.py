"""Crash safety: kill -9 loses at most the last second; the launcher's restart continues the dive
in a new part; ``seapick log recover`` makes the cut part a valid, indexed MCAP."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time

from mcap.reader import make_reader

from services.logger.logfile import DiveLog
from shared.bus import Bus, ZenohSettings
from shared.messages import Health, decode
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH
from tests.components.messages import Tick
from tests.foundation.stack import REPO, wait_for
from tests.logger.conftest import SEAPICK, StatusWatch, dive_folders, log_info, seapick

NS = 1_000_000_000


def _publish_numbered(
    bus: Bus, sent: dict[int, int], stop: threading.Event, hz: float = 200.0
) -> None:
    n = 0
    next_t = time.monotonic()
    while not stop.is_set():
        n += 1
        sent[n] = time.time_ns()
        bus.publish(
            HEALTH,
            Health(stamp_ns=sent[n], service="crash", state="ok", counters={"n": n}),
            service="crash",
        )
        next_t += 1.0 / hz
        time.sleep(max(0.0, next_t - time.monotonic()))


def test_kill_9_loses_at_most_the_last_second_and_recover_keeps_every_message(
    bus_factory, logger_factory, tmp_path
):
    bus = bus_factory("crash")
    watch = StatusWatch(bus)
    logger = logger_factory(pre_roll_s=0.0)
    watch.wait(lambda s: s.recording, what="recording")
    time.sleep(0.3)
    sent: dict[int, int] = {}
    stop = threading.Event()
    pub = threading.Thread(target=_publish_numbered, args=(bus, sent, stop))
    pub.start()
    try:
        time.sleep(3.2)
        killed_ns = time.time_ns()
        logger.kill9()
    finally:
        stop.set()
        pub.join()
    part = next(dive_folders(tmp_path / "logs")[0].glob("*.mcap"))
    info = log_info(part)
    assert not info["files"][0]["indexed"]  # cut: no summary, no footer
    out = seapick("log", "recover", str(part), "-o", str(tmp_path / "fixed.mcap"))
    assert out.returncode == 0, out.stderr
    with open(tmp_path / "fixed.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes  # valid and indexed
        got = {
            decode(m.data, Health).counters["n"]
            for _s, ch, m in reader.iter_messages()
            if ch.topic.endswith("crash/health")
        }
        assert any(m.name == "seapick.recovered" for m in reader.iter_metadata())
    must = {n for n, t in sent.items() if t < killed_ns - NS}
    assert must and must <= got, f"lost {len(must - got)} messages older than 1 s before the kill"
    # the scan of the cut file and the recovered file agree message for message
    scanned = [
        m.data for m in DiveLog([part]).messages() if m.channel.topic.endswith("crash/health")
    ]
    recovered = [
        m.data
        for m in DiveLog([tmp_path / "fixed.mcap"]).messages()
        if m.channel.topic.endswith("crash/health")
    ]
    assert scanned == recovered


def test_a_killed_logger_is_restarted_by_the_launcher_and_continues_the_dive(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    logs = tmp_path / "logs"
    launch = tmp_path / "launch.toml"
    launch.write_text(f"""
[launch]
vehicle = "rovc"
simulation = false
[zenoh]
listen = ["{endpoint}"]
[services.logger]
directory = "{logs}"
pre_roll_s = 0.0
[services.pinger]
module = "tests.components.pinger"
timer_hz = 20
""")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("SEAPICK_ZENOH_CONNECT", None)
    launcher = subprocess.Popen(
        [*SEAPICK, "launch", str(launch), "--no-table"],
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = None
    try:
        bus = Bus.open("rovc", "test", ZenohSettings(connect=(endpoint,)))
        pids: dict[str, int] = {}
        bus.subscribe(HEALTH, lambda h: pids.update(h.counters), service="launcher")
        watch = StatusWatch(bus)
        watch.wait(lambda s: s.recording and s.messages > 10, timeout=30, what="a recording logger")
        first = watch.latest
        pid = wait_for(lambda: pids.get("pid.logger"), 10, what="the logger's pid")
        os.kill(pid, signal.SIGKILL)
        watch.wait(
            lambda s: s.part == 2 and s.messages > 10, timeout=30, what="the restarted logger"
        )
        second = watch.latest
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=30)
        if bus is not None:
            bus.close()
    assert launcher.returncode == 0, out
    assert "restarts 1" in out
    assert second.dive_id == first.dive_id  # the same dive, a new part
    (folder,) = dive_folders(logs)
    parts = sorted(folder.glob("*.mcap"))
    assert [p.name for p in parts] == [f"{first.dive_id}_001.mcap", f"{first.dive_id}_002.mcap"]
    info = log_info(folder)
    assert [f["indexed"] for f in info["files"]] == [False, True]
    # the restarted logger wrote what the launcher kept meanwhile: the parts' times meet
    assert all(g["length_s"] < 1.0 for g in info["part_gaps"]), info["part_gaps"]
    record = json.loads((folder / "dive.json").read_text())
    assert [p.get("resumed") for p in record["parts"]] == [False, True] and not record["open"]
    with open(parts[1], "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    assert meta["seapick.dive"]["resumed"] == "true" and meta["seapick.dive"]["part"] == "2"
    ticks = [
        decode(m.data, Tick).n for m in DiveLog([folder]).messages({"seapick/rovc/pinger/ticks"})
    ]

    # the pinger ran on (20 Hz): ticks only go forward, none twice, and at most a second of
    # them lost: the restarted logger wrote what the launcher kept while it was down
    jumps = [b - a for a, b in zip(ticks, ticks[1:], strict=False)]
    assert min(jumps) == 1 and max(jumps) <= 20, max(jumps)
    out = seapick("log", "recover", str(parts[0]))
    assert out.returncode == 0 and "stopped at byte" in out.stdout, out.stdout + out.stderr
