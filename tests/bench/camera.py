"""Benchmark: camera streaming and the simulated cameras.

    .venv/bin/python tests/bench/camera.py [--seconds 10] [--skip-sim | --only-sim]
        [--sim-size 640x480] [--sim-fps 5,2]

1. Two camera services at 1280 x 720, 30 fps (OpenCV decoding an MJPEG clip, as from a USB
   camera, and re-encoding JPEG) through Zenoh to a subscriber in another process that decodes
   every frame: achieved fps, end-to-end latency (capture stamp -> decoded) p50/p99 (target
   p99 <= 50 ms), CPU per camera process, and the command round trip p50/p99 of the foundation
   benchmark (tests/bench/bus.py's server) measured at the same time, against idle.
2. The renderer: render and JPEG-encode time per frame, top and side, 640 x 480 and 1280 x 720.
3. The simulated cameras in a sim stack at 10x: sim.clock + sim.camera top (5 fps) and side
   (2 fps) + their camera services, over a vehicle hovering above an animal: frame rates in
   sim time and the CPU they take of 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.messages import CompressedImage, Health  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.topics import HEALTH, topic  # noqa: E402
from tests.bench import bus as bus_bench  # noqa: E402
from tests.components.messages import Ping  # noqa: E402
from tests.foundation.stack import spawn_component, stop  # noqa: E402

IMAGE = topic("camera/{camera}/image")
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def pct(samples: list[float], q: float) -> float:
    s = sorted(samples)
    return s[min(int(q * (len(s) - 1)), len(s) - 1)] if s else float("nan")


def make_clip(path: Path, size=(1280, 720), fps=30.0, n=90) -> Path:
    """An MJPEG clip with moving content (what a USB camera sends)."""
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    rng = np.random.default_rng(1)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (size[1], size[0], 3)).astype(np.uint8), (0, 0), 6)
    for i in range(n):
        frame = np.roll(base, 7 * i, axis=1)
        cv2.circle(frame, (100 + 10 * i, 360), 60, (40, 200, 90), -1)
        out.write(frame)
    out.release()
    return path


# -- the subscriber process -------------------------------------------------------------------
def subscriber(endpoint: str, seconds: float) -> None:
    """Decode every frame of every camera; print fps and latency per camera as JSON."""
    bus = Bus.open("rov1", "viewer", ZenohSettings(connect=(endpoint,)))
    lock = threading.Lock()
    seen: dict[str, list[tuple[float, float]]] = {}

    def on_frame(msg: CompressedImage, key: str) -> None:
        img = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_COLOR)
        done = time.time_ns()
        if img is None:
            return
        with lock:
            seen.setdefault(key.split("/")[3], []).append(
                (time.monotonic(), (done - msg.stamp_ns) / 1e6)
            )

    bus.subscribe(IMAGE, on_frame, with_key=True)
    print("ready", flush=True)
    time.sleep(seconds)
    with lock:
        report = {}
        for name, rows in seen.items():
            rows = rows[len(rows) // 10 :]  # skip the start
            t = [r[0] for r in rows]
            lat = [r[1] for r in rows]
            report[name] = {
                "fps": (len(t) - 1) / (t[-1] - t[0]) if len(t) > 2 else 0.0,
                "p50_ms": pct(lat, 0.5),
                "p99_ms": pct(lat, 0.99),
                "frames": len(rows),
            }
    print(json.dumps(report), flush=True)
    bus.close()


def ping_round_trips(bus: Bus, seconds: float) -> list[float]:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t0 = time.perf_counter()
        bus.request(bus_bench.PING, Ping(text="x"))
        out.append(time.perf_counter() - t0)
        time.sleep(0.002)
    return out


def streaming(seconds: float, tmp: Path) -> None:
    print("\n1. two cameras, 1280 x 720 at 30 fps, to a subscriber in another process")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, PYTHONPATH=str(REPO))
    server = bus_bench.spawn("--serve", endpoint)
    client = Bus.open("bench", "client", ZenohSettings(connect=(endpoint,)))
    procs: list[subprocess.Popen] = []
    try:
        time.sleep(0.5)
        idle = ping_round_trips(client, 3.0)
        clips = [make_clip(tmp / f"cam{i}.avi") for i in range(2)]
        for i, clip in enumerate(clips):
            procs.append(
                spawn_component(
                    "services.camera",
                    f"camera_{i}",
                    endpoint,
                    env,
                    {"name": f"cam{i}", "source": str(clip), "fps": 30.0, "jpeg_quality": 85},
                )
            )
        time.sleep(3.0)  # start-up
        viewer = subprocess.Popen(
            [sys.executable, __file__, "--subscriber", endpoint, "--seconds", str(seconds)],
            stdout=subprocess.PIPE,
            text=True,
            cwd=REPO,
        )
        assert viewer.stdout.readline().strip() == "ready"
        cpu0 = [cpu_seconds(p.pid) for p in procs]
        t0 = time.monotonic()
        busy = ping_round_trips(client, seconds * 0.9)
        report = json.loads(viewer.stdout.readline())
        cpu = [
            (cpu_seconds(p.pid) - c) / (time.monotonic() - t0)
            for p, c in zip(procs, cpu0, strict=True)
        ]
        viewer.wait(10)
    finally:
        for p in procs:
            stop(p)
        server.kill()
        client.close()
        router.close()
    for i in range(2):
        r = report.get(f"cam{i}", {})
        print(
            f"  cam{i}: {r.get('fps', 0):5.1f} fps   latency p50 {r.get('p50_ms', float('nan')):5.1f} ms"
            f"  p99 {r.get('p99_ms', float('nan')):5.1f} ms (target <= 50)   CPU {cpu[i] * 100:4.0f} % of a core"
        )
    (im, ip), (bm, bp) = bus_bench.stats(idle), bus_bench.stats(busy)
    print(f"  command round trip idle     : p50 {im:.3f} ms  p99 {ip:.3f} ms")
    print(
        f"  command round trip streaming: p50 {bm:.3f} ms  p99 {bp:.3f} ms  (p99 ratio {bp / ip:.2f}x)"
    )


def rendering() -> None:
    from sim.camera import DEFAULT_HFOV_DEG
    from sim.camera.geometry import CameraRig, pose_framing
    from sim.camera.parts import ArmView
    from sim.camera.renderer import Renderer, encode_jpeg
    from sim.world import generate

    print("\n2. renderer (one thread, CPU time per frame), median over 40 frames, a busy seabed")
    cv2.setNumThreads(1)
    world = generate({"world_seed": 1})
    for w, h in ((640, 480), (1280, 720)):
        for name in ("top", "side"):
            rig = CameraRig.of(name, w, h, math.radians(DEFAULT_HFOV_DEG[name]))
            r = Renderer(world, rig)
            a = world.animals[0]
            pose = pose_framing(rig, a.north_m, a.east_m, world.depth_m, 0.5, 0.3)
            arm = ArmView.rest() if name == "top" else None
            r.render(pose, None, arm, 0)
            rt, et = [], []
            for i in range(40):  # thread CPU time: what a frame costs, whatever else runs
                t0 = time.thread_time()
                img = r.render(pose, None, arm, i)
                t1 = time.thread_time()
                encode_jpeg(img, 85)
                rt.append(t1 - t0)
                et.append(time.thread_time() - t1)
            print(
                f"  {name:4s} {w}x{h}: render {np.median(rt) * 1e3:5.1f} ms  encode {np.median(et) * 1e3:4.1f} ms"
                f"  -> {1 / (np.median(rt) + np.median(et)):5.0f} frames/s of one core"
            )


SIM_LAUNCH = """
[launch]
simulation = true
speed = 10.0
[zenoh]
listen = ["{endpoint}"]
[sim.clock]
[sim.camera_top]
component = "camera"
name = "top"
width = {width}
height = {height}
fps = {top_fps}
[sim.camera_side]
component = "camera"
name = "side"
width = {width}
height = {height}
fps = {side_fps}
[services.camera_top]
component = "camera"
name = "top"
[services.camera_side]
component = "camera"
name = "side"
"""


def sim_stack(
    seconds: float, tmp: Path, width: int, height: int, top_fps: float, side_fps: float
) -> None:
    print(
        f"\n3. simulated cameras in a sim stack at 10x (top {top_fps:g} fps, side {side_fps:g} fps"
        f" in sim time, {width} x {height})"
    )
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    path = tmp / "sim.toml"
    path.write_text(
        SIM_LAUNCH.format(
            endpoint=endpoint, width=width, height=height, top_fps=top_fps, side_fps=side_fps
        )
    )
    launcher = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "launch", str(path), "--no-table"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    bus = Bus.open("rov1", "bench", ZenohSettings(connect=(endpoint,)))
    health: dict[str, Health] = {}
    bus.subscribe(HEALTH, lambda h: health.__setitem__(h.service, h))
    stopping = threading.Event()
    feeder = threading.Thread(target=_hover, args=(bus, stopping), daemon=True)
    feeder.start()
    try:
        time.sleep(6.0)
        pids = {name: h.pid for name, h in health.items() if "camera" in name}
        cpu0 = {n: cpu_seconds(p) for n, p in pids.items()}
        frames0 = {n: health[n].counters.get("frames", 0) for n in pids}
        t0 = time.monotonic()
        time.sleep(seconds)
        dt = time.monotonic() - t0
        total = 0.0
        for n in sorted(pids):
            c = (cpu_seconds(pids[n]) - cpu0[n]) / dt
            total += c
            wall_fps = (health[n].counters.get("frames", 0) - frames0[n]) / dt
            extra = ""
            if n.startswith("sim."):
                extra = f"  render {health[n].figures.get('render_ms', 0):4.1f} ms  encode {health[n].figures.get('encode_ms', 0):4.1f} ms"
            print(
                f"  {n:16s} {wall_fps:5.1f} frames/s wall = {wall_fps / 10:4.1f} fps sim   CPU {c * 100:4.0f} %{extra}"
            )
        print(
            f"  all four camera processes: {total * 100:.0f} % of one core = {total / 2 * 100:.0f} % of the 2 cores"
        )
    finally:
        stopping.set()
        feeder.join(2)
        bus.close()
        launcher.terminate()
        launcher.wait(20)


def _hover(bus: Bus, stopping: threading.Event) -> None:
    """Stand in for sim.vehicle: the truth of a vehicle hovering over an animal (20 Hz wall)."""
    from shared.messages import SimVehicleTruth
    from sim.camera.geometry import CameraRig, pose_framing
    from sim.world import generate

    world = generate({"world_seed": 1})
    a = world.animals[0]
    pose = pose_framing(
        CameraRig.of("top", 640, 480, 1.4), a.north_m, a.east_m, world.depth_m, 0.5, 0.3
    )
    truth = SimVehicleTruth(
        position_ned_m=(pose.north_m, pose.east_m, pose.depth_m),
        velocity_ned_m_s=(0.0, 0.0, 0.0),
        yaw_rad=pose.yaw_rad,
        depth_m=pose.depth_m,
        altitude_m=0.5,
        seabed_depth_m=world.depth_m,
    )
    while not stopping.is_set():
        bus.publish(topic("sim/vehicle/truth"), truth)
        time.sleep(0.05)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--subscriber")
    ap.add_argument("--skip-sim", action="store_true")
    ap.add_argument("--only-sim", action="store_true")
    ap.add_argument(
        "--sim-size", default="640x480", help="sim camera size (deploy/sim.toml: 320x240)"
    )
    ap.add_argument(
        "--sim-fps", default="5,2", help="top,side fps in sim time (deploy/sim.toml: 3,1)"
    )
    args = ap.parse_args()
    if args.subscriber:
        return subscriber(args.subscriber, args.seconds)
    import tempfile

    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    width, height = (int(v) for v in args.sim_size.split("x"))
    top_fps, side_fps = (float(v) for v in args.sim_fps.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        if not args.only_sim:
            streaming(args.seconds, Path(tmp))
            rendering()
        if not args.skip_sim:
            sim_stack(args.seconds, Path(tmp), width, height, top_fps, side_fps)


if __name__ == "__main__":
    main()
