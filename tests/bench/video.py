"""Benchmark: the camera path for real cameras — JPEG passthrough, H.264 passthrough and the
re-encode (H.264 decoded and sent as JPEG, what every frame cost before passthrough).

    .venv/bin/python tests/bench/video.py [--seconds 10] [--size 1280x720] [--fps 30]
        [--modes jpeg,h264,reencode]

Beside a whole simulated dive (`seapick dive --sim`, started first; --no-dive leaves it out).
Per mode: two camera services, each reading its own loopback source at 1280 x 720, 30 fps (an
HTTP MJPEG stream as IP cameras send it, or an RTSP H.264 stream as BlueOS's camera manager
does), publish through a Zenoh router to a subscriber in this process that does not decode.
Printed per mode: frames per second received, latency p50/p99 from the frame's stamp (the
capture time on the camera's clock; for H.264 the source's presentation time, anchored at the
first frame) and, for the passthroughs, from the moment the source sent that frame (found by
its bytes), and the CPU of the two camera processes (cores). Goals (issue 18): p99 <= 50 ms
for both passthroughs, passthrough CPU <= 1/5 of the re-encode.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from shared.bus import ZenohSettings  # noqa: E402
from shared.messages import CompressedImage, CompressedVideo, decode  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.video.annexb import nal_units  # noqa: E402
from shared.video.h264 import H264Encoder  # noqa: E402
from tests.bench.camera import cpu_seconds, pct  # noqa: E402
from tests.camera.media import HttpMjpeg  # noqa: E402
from tests.camera.rtsp import RtspServer  # noqa: E402
from tests.foundation.stack import spawn_component, stop  # noqa: E402

FRAMES = 60  # distinct frames per source, looped


def moving(i: int, size: tuple[int, int]) -> np.ndarray:
    """A textured scene panning and a disc crossing it (compresses like a camera's view)."""
    w, h = size
    rng = np.random.default_rng(1)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w, 3)).astype(np.uint8), (0, 0), 6)
    frame = np.roll(base, 7 * i, axis=1)
    cv2.circle(frame, (100 + 15 * i % w, h // 2), 60, (40, 200, 90), -1)
    return frame


def sources(size: tuple[int, int], fps: float) -> tuple[list[bytes], list[tuple]]:
    frames = [moving(i, size) for i in range(FRAMES)]
    jpegs = [cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes() for f in frames]
    enc = H264Encoder(size[0], size[1], fps, gop=int(fps), threads=2)
    units = []
    for i, f in enumerate(frames):
        units += [(u.data, u.keyframe, u.pts_ns) for u in enc.encode(f, int(i * 1e9 / fps))]
    units += [(u.data, u.keyframe, u.pts_ns) for u in enc.flush()]
    return jpegs, units


class Receiver:
    """Stamps and source-to-here latency of every frame; no decode."""

    def __init__(self, session: zenoh.Session, key: str, kind: type, lookup) -> None:
        self.kind, self.lookup = kind, lookup
        self.rows: list[tuple[float, float, float | None]] = []
        self._lock = threading.Lock()
        self.recording = False
        self.sub = session.declare_subscriber(key, self._on)

    def _on(self, sample) -> None:
        now_mono, now_ns = time.monotonic(), time.time_ns()
        if not self.recording:
            return
        msg = decode(bytes(sample.payload), self.kind)
        sent = self.lookup(msg.data) if self.lookup else None
        row = (now_mono, (now_ns - msg.stamp_ns) / 1e6, None if sent is None else sent * 1e3)
        with self._lock:
            self.rows.append(row)

    def report(self) -> dict:
        with self._lock:
            rows = list(self.rows)
        t = [r[0] for r in rows]
        stamp = [r[1] for r in rows]
        source = [r[0] * 1e3 - r[2] for r in rows if r[2] is not None]
        return {
            "fps": (len(t) - 1) / (t[-1] - t[0]) / 2 if len(t) > 2 else 0.0,
            "stamp": (pct(stamp, 0.5), pct(stamp, 0.99)),
            "source": (pct(source, 0.5), pct(source, 0.99)) if source else None,
        }


def run_mode(mode: str, seconds: float, size, fps: float, media, env) -> dict:
    jpegs, units = media
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    session = zenoh.open(ZenohSettings(connect=(endpoint,)).to_config())
    servers, procs = [], []
    try:
        if mode == "jpeg":
            servers = [HttpMjpeg(jpegs, fps) for _ in range(2)]
            index = {j: i for i, j in enumerate(jpegs)}
            key, kind = "seapick/rov1/camera/*/image", CompressedImage

            def lookup(data: bytes, s=servers) -> float | None:
                i = index.get(data)
                return None if i is None else max(srv.sent_at.get(i, 0.0) for srv in s)
        else:
            servers = [RtspServer(units, fps) for _ in range(2)]
            index = {tuple(nal_units(u)): i for i, (u, _, _) in enumerate(units)}
            reencode = mode == "reencode"
            key = "seapick/rov1/camera/*/" + ("image" if reencode else "video")
            kind = CompressedImage if reencode else CompressedVideo

            def lookup(data: bytes, s=servers) -> float | None:
                i = index.get(tuple(nal_units(data)))
                return None if i is None else max(srv.sent_at.get(i, 0.0) for srv in s)

            lookup = None if reencode else lookup
        receiver = Receiver(session, key, kind, lookup)
        for i, srv in enumerate(servers):
            config = {"name": f"cam{i}", "source": srv.url, "image_fps": 0.0}
            if mode == "reencode":
                config.update(codec="jpeg", jpeg_quality=85)
            procs.append(spawn_component("services.camera", f"camera_{i}", endpoint, env, config))
        time.sleep(4.0)  # start-up: FFmpeg's probing, the first keyframe
        receiver.recording = True
        cpu0, t0 = [cpu_seconds(p.pid) for p in procs], time.monotonic()
        time.sleep(seconds)
        cpu = sum(cpu_seconds(p.pid) - c for p, c in zip(procs, cpu0, strict=True))
        out = receiver.report()
        out["cpu"] = cpu / (time.monotonic() - t0)
        receiver.sub.undeclare()
        return out
    finally:
        for p in procs:
            stop(p)
        for srv in servers:
            srv.close()
        session.close()
        router.close()


def start_dive(env: dict) -> subprocess.Popen:
    """A whole simulated dive (its own router and ports, its log in a temporary folder),
    running beside the cameras until the benchmark ends."""
    out = tempfile.mkdtemp(prefix="seapick-bench-video-")
    cmd = [sys.executable, "-m", "shared.cli", "dive", "--sim", "--quiet", "--timeout", "3600",
           "--log-dir", out]  # fmt: skip
    dive = subprocess.Popen(
        cmd, cwd=out, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    time.sleep(20.0)  # its start-up (router, 13 processes) is not what is measured
    return dive


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--modes", default="jpeg,h264,reencode")
    ap.add_argument(
        "--no-dive",
        action="store_true",
        help="without the simulated dive that runs beside the cameras by default (issue 18: "
        "the figures are taken beside a running dive)",
    )
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    print(f"two cameras, {size[0]} x {size[1]} at {args.fps:g} fps, {args.seconds:g} s per mode")
    media = sources(size, args.fps)
    jpeg_kb = np.mean([len(j) for j in media[0]]) / 1024
    h264_kb = np.mean([len(u) for u, _, _ in media[1]]) / 1024
    print(f"  source frames: JPEG {jpeg_kb:.0f} kB, H.264 {h264_kb:.0f} kB (mean)")
    results = {}
    dive = None if args.no_dive else start_dive(env)
    try:
        for mode in args.modes.split(","):
            results[mode] = run_mode(mode, args.seconds, size, args.fps, media, env)
    finally:
        if dive is not None:
            alive = dive.poll() is None
            dive.send_signal(signal.SIGINT)
            dive.wait(timeout=60)
            print(f"  beside a simulated dive (seapick dive --sim): {'ran' if alive else 'ENDED EARLY'}"
                  " throughout")  # fmt: skip

    def ms(pair) -> str:
        return "     -        " if pair is None else f"{pair[0]:6.1f} {pair[1]:7.1f}"

    print("\n  mode       fps/cam   stamp p50   p99   source p50   p99   CPU (cores, 2 cams)")
    for mode, r in results.items():
        print(
            f"  {mode:9s} {r['fps']:7.1f}   {ms(r['stamp'])}   {ms(r['source'])}   {r['cpu']:.2f}"
        )
    if {"jpeg", "h264", "reencode"} <= results.keys() and results["reencode"]["cpu"] > 0:
        for mode in ("jpeg", "h264"):
            ratio = results[mode]["cpu"] / results["reencode"]["cpu"]
            print(f"  {mode} CPU / re-encode CPU: {ratio:.2f} (goal <= 0.20)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
