"""``seapick log export|frames|plot`` on a real logged dive; the .tlog read back by pymavlink
and MAVProxy's mavlogdump."""

from __future__ import annotations

import base64
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
from pymavlink import mavutil

from services.logger.channels import ChannelCatalog
from services.logger.divefiles import PartSettings, PartWriter
from services.logger.logfile import DiveLog
from services.logger.samplequeue import Sample
from shared.messages import Health, encode, encoding_of
from tests.logger.conftest import seapick


def test_csv_export_has_one_table_per_topic(logged_dive, tmp_path):
    folder = logged_dive["folder"]
    out = seapick(
        "log",
        "export",
        str(folder),
        "--topics",
        "vehicle/telemetry",
        "camera/*/image",
        "--csv",
        str(tmp_path / "csv"),
    )
    assert out.returncode == 0, out.stderr
    files = sorted(p.name for p in (tmp_path / "csv").iterdir())
    assert files == ["seapick.rov1.camera.top.image.csv", "seapick.rov1.vehicle.telemetry.csv"]
    with open(tmp_path / "csv" / "seapick.rov1.vehicle.telemetry.csv") as f:
        rows = list(csv.DictReader(f))
    counts = logged_dive["counts"]
    assert len(rows) == counts["seapick/rov1/vehicle/telemetry"]
    assert {
        "log_time_ns",
        "publish_time_ns",
        "sequence",
        "depth_m",
        "position_ned_m.0",
        "armed",
    } <= set(rows[0])
    assert float(rows[0]["depth_m"]) > 0 and rows[0]["armed"] == "True"
    with open(tmp_path / "csv" / "seapick.rov1.camera.top.image.csv") as f:
        images = list(csv.DictReader(f))
    assert "data" not in images[0] and int(images[0]["data_bytes"]) > 1000  # no base64 in CSV


def test_tlog_export_is_read_back_by_pymavlink_and_mavlogdump(logged_dive, tmp_path):
    folder = logged_dive["folder"]
    tlog = tmp_path / "dive.tlog"
    out = seapick("log", "export", str(folder), "--tlog", str(tlog))
    assert out.returncode == 0, out.stderr
    packets = [m for m in DiveLog([folder]).messages({"seapick/rov1/vehicle/mavlink"})]
    assert len(packets) == logged_dive["counts"]["seapick/rov1/vehicle/mavlink"] > 20
    conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    read = []
    while (msg := conn.recv_match()) is not None:
        read.append((msg.get_type(), conn.timestamp, bytes(msg.get_msgbuf())))
    want = [json.loads(m.data) for m in packets]
    assert [r[0] for r in read] == [w["name"] for w in want]
    assert [r[2] for r in read] == [base64.b64decode(w["data"]) for w in want]
    assert abs(read[0][1] - want[0]["stamp_ns"] / 1e9) < 1e-5  # times kept (µs)
    rx = tmp_path / "rx.tlog"
    assert (
        seapick("log", "export", str(folder), "--tlog", str(rx), "--direction", "rx").returncode
        == 0
    )
    conn = mavutil.mavlink_connection(str(rx))
    n_rx = sum(1 for _ in iter(conn.recv_match, None))
    assert n_rx == sum(1 for w in want if w["direction"] == "rx") < len(want)
    dump = shutil.which("mavlogdump.py", path=str(Path(sys.executable).parent))
    assert dump, "MAVProxy's mavlogdump.py is a dev dependency"
    out = subprocess.run(
        [sys.executable, dump, "--types", "HEARTBEAT", str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("HEARTBEAT") == sum(1 for w in want if w["name"] == "HEARTBEAT") > 0


def test_tlog_export_without_mavlink_says_so(tmp_path, logged_dive):
    out = seapick(
        "log",
        "export",
        str(logged_dive["folder"]),
        "--topics",
        "vehicle/telemetry",
        "--tlog",
        str(tmp_path / "x.tlog"),
        "--csv",
        str(tmp_path / "csv"),
    )
    assert out.returncode == 0  # with --csv, --topics selects the CSV tables, not MAVLink
    out = seapick(
        "log",
        "export",
        str(logged_dive["folder"]),
        "--topics",
        "camera/*/image",
        "--tlog",
        str(tmp_path / "y.tlog"),
    )
    assert (
        out.returncode == 0 and "0 MAVLink frames" in out.stdout and "were not frames" in out.stdout
    )
    out = seapick("log", "export", str(logged_dive["folder"]))
    assert out.returncode == 2 and "--csv" in out.stderr


def test_frames_as_jpegs_and_mp4(logged_dive, tmp_path):
    folder = logged_dive["folder"]
    n = logged_dive["counts"]["seapick/rov1/camera/top/image"]
    out = seapick("log", "frames", str(folder), "--camera", "top", "-o", str(tmp_path / "jpg"))
    assert out.returncode == 0, out.stderr
    jpgs = sorted((tmp_path / "jpg").glob("*.jpg"))
    assert len(jpgs) == n and cv2.imread(str(jpgs[0])).shape == (240, 320, 3)
    with open(tmp_path / "jpg" / "index.csv") as f:
        assert len(list(csv.DictReader(f))) == n
    out = seapick("log", "frames", str(folder), "--camera", "top", "-o", str(tmp_path / "top.mp4"))
    assert out.returncode == 0, out.stderr
    video = cv2.VideoCapture(str(tmp_path / "top.mp4"))
    frames = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    assert frames == n and 8 < video.get(cv2.CAP_PROP_FPS) < 12
    out = seapick("log", "frames", str(folder), "--camera", "bow", "-o", str(tmp_path / "x"))
    assert (
        out.returncode == 2 and "no camera 'bow'" in out.stderr and "camera/top/image" in out.stderr
    )


def test_plot_report_draws_every_panel(logged_dive, tmp_path):
    out = seapick(
        "log",
        "plot",
        str(logged_dive["folder"]),
        "-o",
        str(tmp_path / "report.html"),
        "--png",
        str(tmp_path / "png"),
    )
    assert out.returncode == 0, out.stderr
    assert "6 of 6 plots" in out.stdout, out.stdout
    pngs = sorted(p.stem for p in (tmp_path / "png").glob("*.png"))
    assert pngs == ["arm", "depth", "heading", "pressures", "timeline", "track"]
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6 and logged_dive["folder"].name in html
    assert cv2.imread(str(tmp_path / "png" / "depth.png")) is not None


def test_plot_of_a_log_without_those_topics_says_which_are_missing(tmp_path):
    w = PartWriter(
        tmp_path / "health.mcap", PartSettings(), ChannelCatalog(), {}, (), time.time_ns(), {}
    )
    for i in range(5):
        w.write(
            Sample(
                "seapick/rov1/x/health",
                encoding_of(Health),
                encode(Health(stamp_ns=i + 1, service="x", state="ok")),
                time.time_ns(),
            )
        )
    w.close()
    out = seapick("log", "plot", str(tmp_path / "health.mcap"), "-o", str(tmp_path / "r.html"))
    assert out.returncode == 0, out.stderr
    assert (
        "0 of 6 plots (no data for depth, heading, track, arm, pressures, timeline)" in out.stdout
    )
    assert "no data" in (tmp_path / "r.html").read_text()
    out = seapick("log", "plot", str(tmp_path / "nothing.mcap"), "-o", str(tmp_path / "r.html"))
    assert out.returncode == 2 and "no such file" in out.stderr


def test_info_prints_topics_metadata_events_and_file_state(logged_dive):
    out = seapick("log", "info", str(logged_dive["folder"]))
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "topics (under seapick/rov1/)" in text and "vehicle/telemetry" in text
    assert "seapick.dive" in text and logged_dive["folder"].name in text and "indexed" in text
    assert "mission events" in text and "pick_attempt" in text
    assert "attachments: launch/dive.toml" in text
