"""``seapick replay`` as a user runs it: a real logged dive republished into fresh subscribers."""

from __future__ import annotations

import json
import os
import pty
import subprocess
import threading
import time
from collections import defaultdict

import numpy as np
import pytest

from services.logger.channels import ChannelCatalog
from services.logger.divefiles import PartSettings, PartWriter
from services.logger.logfile import DiveLog
from services.logger.replay import qos_class
from services.logger.samplequeue import Sample
from shared.bus.qos import QOS
from shared.messages import Clock, Health, decode, encode, encoding_of
from tests.foundation.stack import REPO, wait_for
from tests.logger.conftest import SEAPICK, seapick

NS = 1_000_000_000


class Capture:
    """A fresh raw subscriber: (receive time, key, encoding, payload) of every sample."""

    def __init__(self, bus, key: str = "seapick/**") -> None:
        self.got: list[tuple[int, str, str, bytes]] = []
        self._lock = threading.Lock()
        self._sub = bus.session.declare_subscriber(key, self._on)

    def _on(self, s) -> None:
        t = time.monotonic_ns()
        with self._lock:
            self.got.append((t, str(s.key_expr), str(s.encoding), s.payload.to_bytes()))

    def keys(self) -> set[str]:
        return {k for _t, k, _e, _p in self.got}


def replay(router: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return seapick(
        "replay",
        *args,
        "--connect",
        router,
        "--no-keys",
        "--delay",
        "0.5",
        env=env,
        timeout=timeout,
    )


def test_replay_reproduces_the_messages_in_order_with_their_timing(
    logged_dive, router, bus_factory, tmp_path
):
    folder = logged_dive["folder"]
    cap = Capture(bus_factory("sub"))
    stats = tmp_path / "stats.json"
    out = replay(router, str(folder), "--exclude", "logger/**", "--stats", str(stats))
    assert out.returncode == 0, out.stderr
    time.sleep(0.3)
    recorded = [m for m in DiveLog([folder]).messages() if "/logger/" not in m.channel.topic]
    got = cap.got
    assert len(got) == len(recorded)
    # the same messages: keys, encodings and payloads, and per key in the same order
    per_key_rec, per_key_got = defaultdict(list), defaultdict(list)
    for m in recorded:
        per_key_rec[m.channel.topic].append((m.channel.zenoh_encoding, m.data))
    for _t, k, e, p in got:
        per_key_got[k].append((e, p))
    assert per_key_got == per_key_rec

    # one order overall among messages of one priority (Zenoh queues priorities separately)
    def priority(key: str) -> str:
        return str(QOS[qos_class(key)].priority)

    for q in {priority(m.channel.topic) for m in recorded}:
        rec = [m.data for m in recorded if priority(m.channel.topic) == q]
        assert [p for _t, k, _e, p in got if priority(k) == q] == rec, q
    # timing is kept: never early, so the receive times span at least the log's time (less the
    # first message's lateness); how late, on this machine, is tests/bench/replay.py's figure
    index = {(m.channel.topic, m.data): m.log_time_ns for m in recorded}
    t_rx = np.array([t for t, *_ in got], float)
    t_log = np.array([index[(k, p)] for _t, k, _e, p in got], float)
    assert (t_rx[-1] - t_rx[0]) / NS >= (t_log.max() - t_log.min()) / NS - 0.5
    figures = json.loads(stats.read_text())
    assert figures["published"] == len(recorded) and figures["lateness_ms"]["median"] >= 0.0


def test_topics_window_rate_and_remap(logged_dive, router, bus_factory):
    folder = logged_dive["folder"]
    cap = Capture(bus_factory("sub"))
    t0 = time.monotonic()
    out = replay(
        router,
        str(folder),
        "--topics",
        "vehicle/*",
        "--exclude",
        "vehicle/mavlink",
        "--start",
        "1",
        "--end",
        "3",
        "--rate",
        "2",
        "--remap",
        "seapick/rov1=seapick/rep",
    )
    elapsed = time.monotonic() - t0
    assert out.returncode == 0, out.stderr
    time.sleep(0.2)
    log = DiveLog([folder])
    start = log.time_range()[0]
    want = [
        m
        for m in log.messages(
            {"seapick/rov1/vehicle/telemetry", "seapick/rov1/vehicle/tf"},
            start + NS,
            start + 3 * NS,
        )
    ]
    assert cap.keys() == {"seapick/rep/vehicle/telemetry", "seapick/rep/vehicle/tf"}
    assert sorted(p for *_x, p in cap.got) == sorted(m.data for m in want)
    span = (cap.got[-1][0] - cap.got[0][0]) / NS
    recorded_span = (want[-1].log_time_ns - want[0].log_time_ns) / NS
    assert abs(span - recorded_span / 2) < 0.05, (span, recorded_span)
    assert elapsed < 12


def write_log(path, samples) -> None:
    w = PartWriter(path, PartSettings(), ChannelCatalog(), {}, (), time.time_ns(), {})
    for s in samples:
        w.write(s)
    w.close()


def test_clock_follows_the_recorded_sim_clock(router, bus_factory, tmp_path):
    # a simulation logged at 10x: sim time runs 10 s per second of log time
    log0, sim0 = time.time_ns(), 5_000 * NS
    samples = []
    for i in range(101):  # 1 s of log, clock at 100 Hz, health at 10 Hz
        t = log0 + i * NS // 100
        samples.append(
            Sample(
                "seapick/rov1/sim/clock",
                encoding_of(Clock),
                encode(Clock(stamp_ns=sim0 + 10 * (t - log0), speed=10.0)),
                t,
            )
        )
        if i % 10 == 0:
            samples.append(
                Sample(
                    "seapick/rov1/x/health",
                    encoding_of(Health),
                    encode(Health(stamp_ns=sim0 + 10 * (t - log0), service="x", state="ok")),
                    t,
                )
            )
    write_log(tmp_path / "sim.mcap", samples)
    bus = bus_factory("sub")
    clocks: list[tuple[int, Clock]] = []
    healths: list[tuple[int, Health]] = []
    bus.session.declare_subscriber(
        "seapick/rov1/sim/clock",
        lambda s: clocks.append((time.monotonic_ns(), decode(s.payload.to_bytes(), Clock))),
    )
    bus.session.declare_subscriber(
        "seapick/rov1/x/health",
        lambda s: healths.append((time.monotonic_ns(), decode(s.payload.to_bytes(), Health))),
    )
    out = replay(router, str(tmp_path / "sim.mcap"), "--clock", "--clock-hz", "200")
    assert out.returncode == 0, out.stderr
    assert len(healths) == 11 and len(clocks) > 100
    assert all(c.speed == pytest.approx(10.0) and not c.paused for _t, c in clocks)
    stamps = [c.stamp_ns for _t, c in clocks]
    assert stamps == sorted(stamps)
    # the clock's sim time when each message arrived is that message's own sim stamp
    for t_rx, h in healths:
        before = [c for t, c in clocks if t <= t_rx]
        if before:
            # within half the health's period (50 ms of wall at 10x: a loaded machine delays
            # one publication or the other; the replay benchmark measures the lateness)
            assert abs(before[-1].stamp_ns - h.stamp_ns) < 0.5 * NS


def test_loop_and_bad_arguments(router, bus_factory, tmp_path):
    t = time.time_ns()
    write_log(
        tmp_path / "short.mcap",
        [
            Sample(
                "seapick/rov1/x/health",
                encoding_of(Health),
                encode(Health(stamp_ns=t + i, service="x", state="ok", counters={"i": i})),
                t + i * NS // 20,
            )
            for i in range(5)
        ],
    )
    bus = bus_factory("sub")
    cap = Capture(bus)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [
            *SEAPICK,
            "replay",
            str(tmp_path / "short.mcap"),
            "--loop",
            "--no-keys",
            "--connect",
            router,
            "--delay",
            "0.3",
        ],
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(lambda: len(cap.got) >= 15, 40, what="three passes")
    finally:
        proc.terminate()
        proc.communicate(timeout=10)
    counters = [decode(p, Health).counters["i"] for *_x, p in cap.got[:15]]
    assert counters == [0, 1, 2, 3, 4] * 3
    for args, reason in [
        (["--rate", "0.05"], "outside 0.1..50"),
        (["--rate", "x"], "not a number"),
        (["--remap", "a"], "bad remap"),
        (["--start", "100"], "outside the log"),
        (["--topics", "nothing/*"], "no topic to replay"),
        (["--start", "soon"], "bad time"),
    ]:
        out = replay(router, str(tmp_path / "short.mcap"), *args, timeout=30)
        assert out.returncode == 2 and reason in out.stderr, (args, out.stderr)
        assert "Traceback" not in out.stderr
    out = replay(router, str(tmp_path / "missing.mcap"))
    assert out.returncode == 2 and "no such file" in out.stderr


def test_keys_pause_step_and_resume_on_a_terminal(router, bus_factory, tmp_path):
    t = time.time_ns()
    write_log(
        tmp_path / "keys.mcap",
        [
            Sample(
                "seapick/rov1/x/health",
                encoding_of(Health),
                encode(Health(stamp_ns=t + i, service="x", state="ok", counters={"i": i})),
                t + i * NS // 10,
            )
            for i in range(30)
        ],
    )
    cap = Capture(bus_factory("sub"))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [
            *SEAPICK,
            "replay",
            str(tmp_path / "keys.mcap"),
            "--paused",
            "--connect",
            router,
            "--delay",
            "0.3",
            "--no-progress",
        ],
        env=env,
        cwd=REPO,
        stdin=slave,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    os.close(slave)
    try:
        banner = proc.stderr.readline().decode()
        assert "paused" in banner and "keys:" in banner, banner
        time.sleep(0.5)
        assert cap.got == []  # paused
        os.write(master, b"\x1b[C")  # → one message
        wait_for(lambda: len(cap.got) == 1, 15, what="one stepped message")
        os.write(master, b"\x1b[C\x1b[C")
        wait_for(lambda: len(cap.got) == 3, 15, what="two more")
        time.sleep(0.5)
        assert len(cap.got) == 3
        os.write(master, b" ")  # play
        wait_for(lambda: len(cap.got) >= 10, 15, what="playing")
        os.write(master, b" ")  # pause again
        time.sleep(1.0)
        n = len(cap.got)
        time.sleep(0.6)
        assert len(cap.got) == n < 30
        os.write(master, b"q")
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    assert proc.returncode == 0
    counters = [decode(p, Health).counters["i"] for *_x, p in cap.got]
    assert counters == list(range(len(counters)))
