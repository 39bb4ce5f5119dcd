"""The camera service as real processes: a video file and an image folder through OpenCV,
pass-through, calibration, info/snapshot, the source vanishing and coming back (the other
camera unaffected), a slow subscriber, and bad config."""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from shared.bus import CommandRejected
from shared.cli import main
from shared.messages import CameraCalibration, CameraInfo, CompressedImage, Empty, Health
from shared.messages.camera import pinhole_calibration
from shared.topics import HEALTH, topic
from tests.foundation.stack import spawn_component, stop, wait_for

IMAGE = topic("camera/{camera}/image")
CAL = topic("camera/{camera}/calibration")
INFO = topic("camera/{camera}/info")


def make_video(
    path: Path, n: int = 40, size: tuple[int, int] = (320, 240), fps: float = 20.0
) -> Path:
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    assert out.isOpened()
    for i in range(n):
        img = np.full((size[1], size[0], 3), (40 + 4 * i) % 255, np.uint8)
        cv2.putText(
            img, str(i), (20, size[1] // 2), cv2.FONT_HERSHEY_SIMPLEX, 2, (255, 255, 255), 3
        )
        out.write(img)
    out.release()
    return path


def make_folder(path: Path, n: int = 5, size: tuple[int, int] = (200, 150)) -> list[bytes]:
    path.mkdir()
    files = []
    for i in range(n):
        img = np.full((size[1], size[0], 3), 30 * i, np.uint8)
        data = cv2.imencode(".jpg", img)[1].tobytes()
        (path / f"frame_{i:03d}.jpg").write_bytes(data)
        files.append(data)
    return files


class Watch:
    """Frames, calibrations and health of cameras, seen from a test bus."""

    def __init__(self, bus) -> None:
        self.frames: dict[str, list[tuple[float, CompressedImage]]] = {}
        self.cals: dict[str, CameraCalibration] = {}
        self.health: dict[str, Health] = {}
        bus.subscribe(IMAGE, self._frame, with_key=True)
        bus.subscribe(CAL, lambda m, k: self.cals.__setitem__(k.split("/")[3], m), with_key=True)
        bus.subscribe(HEALTH, lambda h: self.health.__setitem__(h.service, h))

    def _frame(self, msg: CompressedImage, key: str) -> None:
        self.frames.setdefault(key.split("/")[3], []).append((time.monotonic(), msg))

    def count(self, name: str) -> int:
        return len(self.frames.get(name, []))

    def rate(self, name: str, since: float) -> float:
        times = [t for t, _ in self.frames.get(name, []) if t >= since]
        return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 2 else 0.0


def camera(router, env, instance: str, **config) -> subprocess.Popen:
    return spawn_component("services.camera", instance, router, env, config)


def test_a_video_file_is_published_resized_with_its_calibration(
    router, child_env, bus_factory, tmp_path
):
    video = make_video(tmp_path / "dive.avi")
    obs = bus_factory("observer")
    watch = Watch(obs)
    proc = camera(
        router,
        child_env,
        "camera_file",
        name="file",
        source=str(video),
        width=160,
        height=120,
        fps=20.0,
        hfov_deg=70.0,
    )
    try:
        wait_for(
            lambda: watch.count("file") > 30 and "file" in watch.cals,
            30,
            what="frames and calibration",
        )
        frames = [m for _, m in watch.frames["file"]]
        img = cv2.imdecode(np.frombuffer(frames[-1].data, np.uint8), cv2.IMREAD_COLOR)
        assert (
            img.shape == (120, 160, 3)
            and frames[-1].format == "jpeg"
            and frames[-1].frame_id == "camera_file"
        )
        seqs = [f.sequence for f in frames]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # nothing lost on an idle link
        assert (
            pytest.approx(pinhole_calibration(160, 120, math.radians(70), "x").K)
            == watch.cals["file"].K
        )
        info = obs.request(INFO, Empty(), camera="file")
        assert isinstance(info, CameraInfo) and info.source_kind == "file" and info.connected
        assert (info.width, info.height) == (160, 120) and 12 < info.fps < 28 and info.encode_ms > 0
        wait_for(
            lambda: watch.health.get("camera_file") and watch.health["camera_file"].state == "ok",
            10,
            what="healthy camera",
        )
        assert watch.health["camera_file"].figures["fps"] > 10
    finally:
        stop(proc)


def test_folder_jpegs_pass_through_untouched_and_loop(router, child_env, bus_factory, tmp_path):
    files = make_folder(tmp_path / "frames")
    obs = bus_factory("observer")
    watch = Watch(obs)
    proc = camera(
        router, child_env, "camera_folder", name="folder", source=str(tmp_path / "frames"), fps=25.0
    )
    try:
        wait_for(lambda: watch.count("folder") > 12, 30, what="folder frames")
        data = [m.data for _, m in watch.frames["folder"]]
        assert all(d in files for d in data)  # byte for byte: no re-encoding
        assert len(set(data)) == len(files)  # every image, then again from the first
        assert obs.request(INFO, Empty(), camera="folder").encode_ms == 0.0
    finally:
        stop(proc)


def test_a_vanished_source_reconnects_and_the_other_camera_is_unaffected(
    router, child_env, bus_factory, tmp_path, capsys
):
    make_folder(tmp_path / "frames")
    video = make_video(tmp_path / "side.avi", n=60)
    obs = bus_factory("observer")
    watch = Watch(obs)
    a = camera(
        router,
        child_env,
        "camera_a",
        name="a",
        source=str(tmp_path / "frames"),
        fps=20.0,
        stale_s=0.5,
        reconnect_min_s=0.2,
        reconnect_max_s=0.5,
    )
    b = camera(
        router,
        child_env,
        "camera_b",
        name="b",
        source=str(video),
        fps=20.0,
        stale_s=0.5,
        reconnect_min_s=0.2,
        reconnect_max_s=0.5,
    )
    try:
        wait_for(lambda: watch.count("a") > 10 and watch.count("b") > 10, 30, what="both cameras")
        assert main(["camera", "list", "--connect", router, "--json"]) == 0
        assert [i["camera"] for i in json.loads(capsys.readouterr().out)] == ["a", "b"]
        # unplug a: its folder goes away mid-stream
        (tmp_path / "frames").rename(tmp_path / "away")
        wait_for(
            lambda: (
                watch.health.get("camera_a")
                and watch.health["camera_a"].state == "degraded"
                and "frames" in watch.health["camera_a"].last_error
            ),
            15,
            what="camera a degraded",
        )
        outage = time.monotonic()
        assert "retrying" in watch.health["camera_a"].last_error
        time.sleep(1.5)
        assert watch.rate("b", outage) > 8  # the other camera streams on (20 fps asked)
        a_during = watch.count("a")
        (tmp_path / "away").rename(tmp_path / "frames")
        wait_for(lambda: watch.count("a") > a_during + 10, 15, what="camera a back")
        wait_for(lambda: watch.health["camera_a"].state == "ok", 10, what="camera a healthy")
        assert obs.request(INFO, Empty(), camera="a").reconnects >= 1
        # a video file deleted mid-stream: noticed even though OpenCV still holds it open
        video.rename(tmp_path / "gone.avi")
        wait_for(
            lambda: (
                watch.health["camera_b"].state == "degraded"
                and "side.avi" in watch.health["camera_b"].last_error
            ),
            15,
            what="camera b degraded",
        )
        (tmp_path / "gone.avi").rename(video)
        n = watch.count("b")
        wait_for(lambda: watch.count("b") > n + 10, 15, what="camera b back")
        assert a.poll() is None and b.poll() is None
    finally:
        out_a, out_b = stop(a), stop(b)
    assert "Traceback" not in out_a + out_b


def test_snapshot_and_list_from_the_command_line(router, child_env, bus_factory, tmp_path, capsys):
    make_folder(tmp_path / "frames")
    obs = bus_factory("observer")
    watch = Watch(obs)
    proc = camera(
        router, child_env, "camera_top", name="top", source=str(tmp_path / "frames"), fps=10.0
    )
    try:
        wait_for(lambda: watch.count("top") > 2, 30, what="frames")
        assert main(["camera", "list", "--connect", router, "--json"]) == 0
        infos = json.loads(capsys.readouterr().out)
        assert [i["camera"] for i in infos] == ["top"] and infos[0]["instance"] == "camera_top"
        out = tmp_path / "snap.jpg"
        assert main(["camera", "snapshot", "top", "-o", str(out), "--connect", router]) == 0
        assert cv2.imread(str(out)).shape == (150, 200, 3)
        assert (
            main(
                ["camera", "snapshot", "bow", "-o", str(out), "--connect", router, "--timeout", "1"]
            )
            == 1
        )
        assert "camera/bow/snapshot" in capsys.readouterr().err
    finally:
        stop(proc)


def test_a_slow_subscriber_loses_frames_but_never_slows_the_camera(
    router, child_env, bus_factory, loop_thread, tmp_path
):
    video = make_video(tmp_path / "fast.avi", n=60, size=(320, 240), fps=30.0)
    obs = bus_factory("observer")
    watch = Watch(obs)
    proc = camera(router, child_env, "camera_fast", name="fast", source=str(video), fps=30.0)

    def round_trips(seconds: float) -> list[float]:
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            s = time.perf_counter()
            obs.request(INFO, Empty(), camera="fast")
            out.append(time.perf_counter() - s)
            time.sleep(0.05)
        return out

    try:
        wait_for(lambda: watch.count("fast") > 30, 30, what="frames")
        t0 = time.monotonic()
        round_trips(2.5)
        alone = watch.rate("fast", t0)
        # one reader blocks its Zenoh delivery thread; another, like a service, takes the
        # newest frame on a loop that is busy for 0.25 s per frame
        stuck = bus_factory("stuck")
        stuck.subscribe(IMAGE, lambda _m: time.sleep(0.25), camera="fast")
        busy = bus_factory("busy", loop=loop_thread.loop)
        busy_seen: list[int] = []

        def crawl(msg: CompressedImage) -> None:
            busy_seen.append(msg.sequence)
            time.sleep(0.25)

        busy.subscribe(IMAGE, crawl, camera="fast", latest=True)
        t1 = time.monotonic()
        rtts = round_trips(3.0)
        slowed = watch.rate("fast", t1)
        assert alone > 10 and slowed > 0.75 * alone, (alone, slowed)  # the publisher keeps its pace
        assert sorted(rtts)[int(0.95 * len(rtts))] < 0.25  # commands still answered promptly
        gaps = np.diff(busy_seen)
        assert len(busy_seen) < 0.5 * slowed * 3.0 and gaps.max() > 3  # it lost frames instead
        assert np.all(gaps > 0)  # and never saw an old one after a new one
    finally:
        stop(proc)


@pytest.mark.parametrize(
    "section, words",
    [
        ('source = "ftp://host/video"', "source: source 'ftp://host/video': unknown URL scheme"),
        ('source = "device:bow"', "a device is an index (0) or a node like /dev/video0"),
        ('name = "top camera"', "name: camera name 'top camera' must be letters"),
        ("fps = -1.0", "fps: -1.0 is below the minimum 0.0 Hz"),
    ],
)
def test_bad_config_is_refused_before_anything_starts(tmp_path, capsys, section, words):
    launch = tmp_path / "bad.toml"
    launch.write_text(
        f'[launch]\nsimulation = false\n[services.camera_top]\ncomponent = "camera"\n{section}\n'
    )
    assert main(["launch", str(launch), "--check"]) == 2
    err = capsys.readouterr().err
    assert f"{launch} [services.camera_top]: " in err and words in err, err


def test_a_missing_calibration_file_stops_the_service_with_the_reason(router, child_env):
    proc = camera(
        router, child_env, "camera_bad", source="sim", calibration_file="/nonexistent/cal.yaml"
    )
    try:
        proc.wait(30)
    finally:
        out = stop(proc)
    assert proc.returncode == 1 and "calibration file /nonexistent/cal.yaml: no such file" in out, (
        out
    )


def test_an_absent_device_or_stream_keeps_retrying_and_says_so(router, child_env, bus_factory):
    """No V4L2 hardware here: an unplugged device node and a dead RTSP server are the same path."""
    obs = bus_factory("observer")
    watch = Watch(obs)
    dev = camera(
        router,
        child_env,
        "camera_dev",
        name="dev",
        source="/dev/video97",
        reconnect_min_s=0.2,
        reconnect_max_s=0.4,
    )
    rtsp = camera(
        router,
        child_env,
        "camera_rtsp",
        name="rtsp",
        source="rtsp://127.0.0.1:9/none",
        open_timeout_s=0.5,
        reconnect_min_s=0.2,
        reconnect_max_s=0.4,
    )
    try:
        wait_for(
            lambda: all(
                n in watch.health
                and watch.health[n].state == "degraded"
                and "retrying" in watch.health[n].last_error
                for n in ("camera_dev", "camera_rtsp")
            ),
            30,
            what="both degraded with the reason",
        )
        assert "no device /dev/video97" in watch.health["camera_dev"].last_error
        assert "rtsp://127.0.0.1:9/none" in watch.health["camera_rtsp"].last_error
        info = obs.request(INFO, Empty(), camera="dev")
        assert not info.connected and info.frames == 0
        with pytest.raises(CommandRejected, match="no frame yet"):
            obs.request(topic("camera/{camera}/snapshot"), Empty(), camera="rtsp")
        assert dev.poll() is None and rtsp.poll() is None
    finally:
        stop(dev), stop(rtsp)
