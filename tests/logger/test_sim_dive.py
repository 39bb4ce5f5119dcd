"""A simulated dive logged: the whole stack of deploy/sim.toml (every twin and service its own
process, the real logger among them) on a private network, checked against an independent
subscriber, then read back by every tool."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import threading
from collections import Counter

import jsonschema
import pytest
from pymavlink import mavutil

from services.logger.logfile import DiveLog
from shared.bus import ZenohSettings
from shared.runtime.launchfile import free_port
from shared.runtime.lockstep import LOCKSTEP_EPOCH_NS
from shared.runtime.logtime import LogTime
from tests.foundation.stack import REPO
from tests.logger.conftest import SEAPICK, dive_folders, foxglove_schema, log_info, seapick

NS = 1_000_000_000
SIM_S = 40.0  # s of sim time the dive runs before it is stopped
SPEED = 5.0
STREAMS = (
    "seapick/rov1/vehicle/telemetry",
    "seapick/rov1/vehicle/mavlink",
    "seapick/rov1/camera/top/image",
    "seapick/rov1/manipulator/state",
    "seapick/rov1/sim/clock",
)


def private_launch(tmp_path) -> tuple[str, str]:
    """deploy/sim.toml on free ports, its own pty path and a log folder in tmp_path."""
    text = (REPO / "deploy" / "sim.toml").read_text()
    zenoh_ep, udp = f"tcp/127.0.0.1:{free_port()}", free_port()
    swaps = {
        'listen = ["tcp/127.0.0.1:7447"]': f'listen = ["{zenoh_ep}"]',
        "udpout:127.0.0.1:14550": f"udpout:127.0.0.1:{udp}",
        "udpin:127.0.0.1:14550": f"udpin:127.0.0.1:{udp}",
        "/tmp/seapick-{vehicle}-pneumatic": str(tmp_path / "pneumatic"),
        'directory = "logs"': f'directory = "{tmp_path / "logs"}"',
        # off in the 10x dive to save a core; this dive checks the raw channel and the .tlog
        "publish_mavlink = false": "publish_mavlink = true",
    }
    for old, new in swaps.items():
        if old not in text:
            pytest.fail(f"deploy/sim.toml changed: {old!r} not found (update this test)")
        text = text.replace(old, new)
    path = tmp_path / "sim.toml"
    path.write_text(text)
    return str(path), zenoh_ep


def test_a_simulated_dive_is_logged_completely_and_every_tool_reads_it(tmp_path):
    import zenoh

    launch, endpoint = private_launch(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("SEAPICK_ZENOH_CONNECT", None)
    got: list[tuple[int, str, bytes]] = []
    lock = threading.Lock()

    # the logger's own timeline (sim time: the sender's lockstep tick), for this subscriber too
    stamper = LogTime(LOCKSTEP_EPOCH_NS)

    seen: set[str] = set()
    enough = threading.Event()  # the dive ran SIM_S of sim time and every stream was heard

    def on_sample(s) -> None:
        key = str(s.key_expr)
        if key.endswith("/sim/clock"):
            stamper.on_clock(s.payload.to_bytes())
        t = stamper.of_sample(s)
        with lock:
            got.append((t, key, s.payload.to_bytes()))
            seen.add(key)
            if t - LOCKSTEP_EPOCH_NS >= SIM_S * NS and set(STREAMS) <= seen:
                enough.set()

    console = tmp_path / "launch.out"
    with console.open("w") as sink:
        proc = subprocess.Popen(
            [
                *SEAPICK,
                "launch",
                launch,
                "--speed",
                str(SPEED),
                "--no-table",
                "--log-dir",
                str(tmp_path / "out"),
            ],
            env=env,
            cwd=tmp_path,
            stdout=sink,
            stderr=subprocess.STDOUT,
        )
    session = zenoh.open(ZenohSettings(connect=(endpoint,)).to_config())  # waits for the router
    sub = session.declare_subscriber("seapick/rov1/**", on_sample)
    try:
        # stopped on an event (sim time reached), never after wall seconds: a loaded machine
        # starts the stack and runs the dive slower, not differently
        while not enough.wait(0.5):
            assert proc.poll() is None, console.read_text()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        sub.undeclare()
        session.close()
    out = console.read_text()
    assert proc.returncode == 0, out
    (folder,) = dive_folders(tmp_path / "logs")
    log = DiveLog([folder])
    recorded = list(log.messages())
    assert len(recorded) > 200
    # an independent subscriber saw the same traffic: every message it got while the logger
    # surely ran is in the log, and every logged one of that time it got too
    # what the launch file tells the logger to leave out (raw sim frames, heavy truths, ...)
    from shared.runtime import launchfile

    (logger,) = [e for e in launchfile.load(launch).entries if e.instance == "logger"]
    left_out = [zenoh.KeyExpr(k) for k in logger.config.exclude_keys]
    mine = [
        (t, k, p) for t, k, p in got if not any(x.intersects(zenoh.KeyExpr(k)) for x in left_out)
    ]
    # a tick the clock published again (nobody had acknowledged it within republish_s, as on a
    # loaded machine) the logger records once: the repeats are the machine's, not the dive's
    last_clock: dict[str, bytes] = {}
    once = []
    for t, k, p in mine:
        if k.endswith(("/sim/clock", "/sim/clock/twins")):
            if last_clock.get(k) == p:
                continue
            last_clock[k] = p
        once.append((t, k, p))
    mine = once
    first, last = recorded[0].log_time_ns, recorded[-1].log_time_ns
    stopping = next(
        (
            t
            for t, k, p in mine
            if k.endswith("/launcher/health") and json.loads(p)["state"] == "stopping"
        ),
        last,
    )
    a, b = max(first, mine[0][0]) + NS, min(last, stopping) - NS // 2
    assert b - a > 3 * NS, (b - a) / NS
    rec_all = Counter((m.channel.topic, m.data) for m in recorded)
    mine_all = Counter((k, p) for _t, k, p in mine)
    mine_in = Counter((k, p) for t, k, p in mine if a <= t <= b)
    rec_in = Counter(
        (m.channel.topic, m.data) for m in recorded if a + NS // 10 <= m.log_time_ns <= b - NS // 10
    )
    assert not (mine_in - rec_all), (
        f"{sum((mine_in - rec_all).values())} published messages not logged"
    )
    assert not (rec_in - mine_all)
    per_topic = Counter(k for k, _p in mine_in.elements())
    for key in STREAMS:
        assert per_topic[key] > 0, key
    # the autopilot's parameters (read at connect, once per dive) and its STATUSTEXTs are in
    # the dive log ([ardusub] item 4)
    logged = Counter(m.channel.topic for m in recorded)
    assert logged["seapick/rov1/vehicle/params"] >= 1
    params = json.loads(next(m.data for m in recorded if m.channel.topic.endswith("/params")))
    assert params["complete"] and {"FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FRAME_CONFIG"} <= set(
        params["params"]
    )
    assert logged["seapick/rov1/vehicle/statustext"] >= 1, "no STATUSTEXT in the dive log"
    # log info agrees with the file, and everything validates
    info = log_info(folder, validate=True)
    assert {k: t["count"] for k, t in info["topics"].items()} == dict(
        Counter(m.channel.topic for m in recorded)
    )
    assert not {k: t["first_invalid"] for k, t in info["topics"].items() if t["invalid"]}
    validators = {}
    for m in recorded:
        name = m.channel.schema_name
        if name.startswith("foxglove.") and m.channel.message_encoding == "json":
            v = validators.get(name) or validators.setdefault(
                name, jsonschema.Draft7Validator(foxglove_schema(name))
            )
            assert v.is_valid(json.loads(m.data)), (
                m.channel.topic,
                next(v.iter_errors(json.loads(m.data))).message,
            )
    dive = next(d for d in info["metadata"] if d["name"] == "seapick.dive")["data"]
    assert dive["launch_file"] == launch
    # log time is sim time (lockstep): the dive's own timeline, the clock's stamps on it
    clock = [m for m in recorded if m.channel.topic.endswith("sim/clock")]
    ratio = (clock[-1].publish_time_ns - clock[0].publish_time_ns) / (
        clock[-1].log_time_ns - clock[0].log_time_ns
    )
    assert abs(ratio - 1.0) < 0.01, ratio
    assert first == LOCKSTEP_EPOCH_NS, "the log does not start at the sim clock's first tick"
    # the vehicle's real MAVLink traffic as a .tlog, read back by pymavlink
    tlog = tmp_path / "dive.tlog"
    assert seapick("log", "export", str(folder), "--tlog", str(tlog)).returncode == 0
    packets = [json.loads(m.data) for m in log.messages({"seapick/rov1/vehicle/mavlink"})]
    conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    frames = [
        bytes(msg.get_msgbuf())
        for msg in iter(conn.recv_match, None)
        if msg.get_type() != "BAD_DATA"
    ]
    assert frames == [base64.b64decode(p["data"]) for p in packets]
    assert {"HEARTBEAT"} <= {p["name"] for p in packets}
    # and the plots find the real fields
    out = seapick("log", "plot", str(folder), "-o", str(tmp_path / "report.html"))
    assert out.returncode == 0, out.stderr
    missing = out.stdout.split("no data for", 1)[1] if "no data for" in out.stdout else ""
    assert not [p for p in ("depth", "arm", "pressures", "timeline") if p in missing], out.stdout
