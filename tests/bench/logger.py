"""Logger benchmark: two 1280 x 720 30 fps camera streams plus all telemetry, then multiples.

    .venv/bin/python tests/bench/logger.py [--seconds 8] [--max-load 20] [--replay-s 30]

For each load multiple k (1, 2, 5, 10, ... every rate times k, same payloads) a publisher
process publishes for ``--seconds`` while a real logger process records it as one dive
(``logger/dive`` start/stop). Reported per level: what was published and recorded, lost
(published but not in the dive, plus camera frame counters that skipped), what the logger
itself counted as dropped (queue full, write errors), its CPU (cores, from /proc), its peak
queue fill, MiB/s to disk and the publisher's achieved rate. The highest k with nothing lost
whose publisher reached its rate is the load it sustains. Then the recorder alone (no
transport) gives its own capacity, and a replay of a synthetic ``--replay-s`` log at rate 1
measures timing drift at a subscriber.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import zenoh  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.messages import (  # noqa: E402
    ArmState,
    Clock,
    DiveRequest,
    FrameTransform,
    FrameTransforms,
    Health,
    MavlinkPacket,
    SequencerState,
    Time,
    VehicleTelemetry,
    encode,
    encoding_of,
)
from shared.messages.foxglove import Quaternion, Vector3  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.topics import topic  # noqa: E402

NS = 1_000_000_000
CAMERAS = ("top", "side")
FPS = 30.0
# (key under seapick/rov1/, rate Hz, message) for "all telemetry"
TELEMETRY_HZ = {
    "vehicle/telemetry": 20.0,
    "vehicle/tf": 20.0,
    "vehicle/mavlink": 120.0,
    "manipulator/state": 25.0,
    "sequencer/state": 2.0,
    "sim/clock": 100.0,
    "camera/top/calibration": 1.0,
    "camera/side/calibration": 1.0,
}
HEALTH_SERVICES = ("vehicle", "manipulator", "camera-top", "camera-side", "sequencer", "teleop")


def _telemetry_payload(key: str, now_ns: int, n: int) -> tuple[bytes, str]:
    t = Time.from_ns(now_ns)
    if key == "vehicle/telemetry":
        m = VehicleTelemetry(
            stamp_ns=now_ns,
            link="connected",
            armed=True,
            mode="ALT_HOLD",
            depth_m=3.2,
            heading_rad=1.0,
            position_ned_m=(1.0, 2.0, 3.2),
            battery_voltage_v=15.9,
        )
    elif key == "vehicle/tf":
        m = FrameTransforms(
            transforms=[
                FrameTransform(
                    timestamp=t,
                    parent_frame_id="ned",
                    child_frame_id="base_link",
                    translation=Vector3(1, 2, 3),
                    rotation=Quaternion(0, 0, 0, 1),
                )
            ]
        )
    elif key == "vehicle/mavlink":
        m = MavlinkPacket(
            stamp_ns=now_ns,
            direction="rx",
            data=bytes(40),
            msgid=30,
            name="ATTITUDE",
            sysid=1,
            compid=1,
        )
    elif key == "manipulator/state":
        m = ArmState(
            stamp_ns=now_ns,
            target_m=[0.0, 0.0, -0.2],
            tip_estimate_m=[0.0, 0.0, -0.2],
            backbone_m=[[0.0, 0.0, -0.02 * i] for i in range(9)],
            setpoints_pa=[2e4] * 10,
            measured_pa=[2e4] * 10,
        )
    elif key == "sequencer/state":
        m = SequencerState(stamp_ns=now_ns, state="search", mission="bench.py", elapsed_s=n / 2)
    elif key == "sim/clock":
        m = Clock(stamp_ns=now_ns)
    else:
        from shared.messages.camera import pinhole_calibration

        m = pinhole_calibration(1280, 720, 1.2, "camera", now_ns)
    return encode(m), encoding_of(type(m))


def publish(endpoint: str, load: float, seconds: float, frames_dir: str) -> None:
    """The publisher process: prints its counts as JSON when done."""
    session = zenoh.open(ZenohSettings(connect=(endpoint,)).to_config())
    from shared.bus.qos import QOS

    frames = [base64.b64encode(p.read_bytes()) for p in sorted(Path(frames_dir).glob("*.jpg"))]
    video, telem = QOS["video"], QOS["telemetry"]
    pubs, streams = {}, []
    for cam in CAMERAS:
        key = f"seapick/rov1/camera/{cam}/image"
        pubs[key] = session.declare_publisher(
            key,
            encoding=zenoh.Encoding("application/json;foxglove.CompressedImage"),
            congestion_control=video.congestion_control,
            priority=video.priority,
        )
        streams.append((key, FPS * load, "image", cam))
    for rel, hz in TELEMETRY_HZ.items():
        key = f"seapick/rov1/{rel}"
        _p, enc = _telemetry_payload(rel, time.time_ns(), 0)
        pubs[key] = session.declare_publisher(
            key,
            encoding=zenoh.Encoding(enc),
            congestion_control=telem.congestion_control,
            priority=telem.priority,
        )
        streams.append((key, hz * load, "telemetry", rel))
    for svc in HEALTH_SERVICES:
        key = f"seapick/rov1/{svc}/health"
        pubs[key] = session.declare_publisher(key, encoding=zenoh.Encoding(encoding_of(Health)))
        streams.append((key, 1.0 * load, "health", svc))
    time.sleep(0.5)
    counts = dict.fromkeys(pubs, 0)
    due = {s[0]: 0.0 for s in streams}
    start = time.monotonic()
    while True:
        now = time.monotonic() - start
        if now >= seconds:
            break
        for key, hz, kind, arg in streams:
            if now < due[key]:
                continue
            due[key] += 1.0 / hz
            if due[key] < now - 0.5:  # far behind: do not burst (the rate is then not reached)
                due[key] = now
            n = counts[key]
            now_ns = time.time_ns()
            if kind == "image":
                payload = b"".join(
                    (
                        b'{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"camera_%s","data":"'
                        % (now_ns // NS, now_ns % NS, arg.encode()),
                        frames[n % len(frames)],
                        b'","format":"jpeg","sequence":%d}' % n,
                    )
                )
            elif kind == "health":
                payload = encode(
                    Health(stamp_ns=now_ns, service=arg, state="ok", counters={"n": n})
                )
            else:
                payload = _telemetry_payload(arg, now_ns, n)[0]
            pubs[key].put(payload)
            counts[key] = n + 1
        nxt = min(due.values()) - (time.monotonic() - start)
        if nxt > 0:
            time.sleep(min(nxt, 0.005))
    elapsed = time.monotonic() - start
    target = sum(hz for _k, hz, _kind, _a in streams) * seconds
    print(json.dumps({"counts": counts, "elapsed_s": elapsed, "target": target}), flush=True)
    session.close()


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def recorded_counts(folder: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    for part in sorted(folder.glob("*.mcap")):
        with open(part, "rb") as f:
            s = make_reader(f).get_summary()
        for cid, n in s.statistics.channel_message_counts.items():
            t = s.channels[cid].topic
            out[t] = out.get(t, 0) + n
    return out


def run_level(env, endpoint, bus, logger_pid, load, seconds, frames_dir, status) -> dict:
    dive = topic("logger/dive")
    reply = bus.request(dive, DiveRequest(action="start", note=f"bench x{load:g}"), timeout=10)
    status.clear()
    cpu0, t0 = cpu_seconds(logger_pid), time.monotonic()
    pub = subprocess.run(
        [
            sys.executable,
            __file__,
            "--publish",
            endpoint,
            "--load",
            str(load),
            "--seconds",
            str(seconds),
            "--frames",
            frames_dir,
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=seconds + 120,
    )
    time.sleep(1.0)  # the tail of the queue reaches the disk
    cpu = (cpu_seconds(logger_pid) - cpu0) / (time.monotonic() - t0)
    bus.request(dive, DiveRequest(action="stop"), timeout=60)
    if pub.returncode != 0:
        raise RuntimeError(pub.stderr)
    report = json.loads(pub.stdout.strip().splitlines()[-1])
    folder = Path(reply.path).parent
    rec = recorded_counts(folder)
    published = report["counts"]
    missing = sum(max(0, n - rec.get(k, 0)) for k, n in published.items())
    healths = [h for h in status if h.service == "logger"]
    last = healths[-1].counters if healths else {}
    fill = max((h.figures.get("queue_fill", 0.0) for h in healths), default=0.0)
    size = sum(p.stat().st_size for p in folder.glob("*.mcap"))
    shutil.rmtree(folder)
    sent = sum(published.values())
    return {
        "load": load,
        "published": sent,
        "target": int(report["target"]),
        "recorded": sum(rec.get(k, 0) for k in published),
        "missing": missing,
        "dropped": last.get("dropped", 0),
        "frames_missed": last.get("frames_missed", 0),
        "cpu_cores": cpu,
        "queue_fill_max": fill,
        "mib_s": size / 2**20 / report["elapsed_s"],
        "reached": sent / max(report["target"], 1),
    }


def make_frames(directory: Path) -> Path:
    from tests.logger.dive import jpeg

    directory.mkdir(parents=True, exist_ok=True)
    for i in range(8):
        (directory / f"{i}.jpg").write_bytes(jpeg(1280, 720, i, quality=85))
    return directory


def bench_logging(args) -> list[dict]:
    tmp = Path(tempfile.mkdtemp(prefix="seapick-bench-logger-"))
    frames_dir = Path(args.frames_cache)
    frame_kb = np.mean([p.stat().st_size for p in frames_dir.glob("*.jpg")]) / 1000
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, SEAPICK_ZENOH_CONNECT=endpoint, PYTHONPATH=str(REPO))
    from tests.foundation.stack import spawn_component, stop

    logger = spawn_component(
        "services.logger",
        "logger",
        endpoint,
        env,
        {"directory": str(tmp / "logs"), "trigger": "command", "pre_roll_s": 0.0},
    )
    bus = Bus.open("rov1", "bench", ZenohSettings(connect=(endpoint,)))
    status: list[Health] = []
    bus.subscribe(topic("{service}/health"), status.append)
    results = []
    print(
        f"frames: 1280x720 JPEG, {frame_kb:.0f} kB each ({frame_kb * 4 / 3:.0f} kB as base64 JSON); "
        f"load x1 = 2 cameras at {FPS:g} fps + {sum(TELEMETRY_HZ.values()) + len(HEALTH_SERVICES):.0f} "
        f"telemetry msg/s; {args.seconds:g} s per level; {os.cpu_count()} cores"
    )
    print(
        f"{'load':>5} {'published':>10} {'reached':>8} {'recorded':>9} {'lost':>8} {'dropped':>8} {'cpu':>6} "
        f"{'queue':>6} {'MiB/s':>7}"
    )
    try:
        time.sleep(2.0)
        for load in [x for x in (1, 2, 5, 10, 15, 20, 30, 40) if x <= args.max_load]:
            r = run_level(
                env, endpoint, bus, logger.pid, load, args.seconds, str(frames_dir), status
            )
            # not recorded (whatever the cause) plus frames lost before the logger saw them
            lost = r["missing"] + r["frames_missed"]
            r["lost"] = lost
            results.append(r)
            print(
                f"{load:>4}x {r['published']:>10} {r['reached']:>7.0%} {r['recorded']:>9} {lost:>8} "
                f"{r['dropped']:>8} {r['cpu_cores']:>6.2f} {r['queue_fill_max']:>6.1%} {r['mib_s']:>7.1f}",
                flush=True,
            )
            if lost or r["reached"] < 0.95:
                break
    except Exception as exc:  # report what was measured so far
        print(f"stopped at this level: {type(exc).__name__}: {exc}")
    finally:
        bus.close()
        out = stop(logger)
        if args.verbose:
            print(out[-2000:])
        router.close()
        shutil.rmtree(tmp, ignore_errors=True)
    return results


def bench_writer(frames_dir: Path, seconds_of_load: float = 20.0) -> dict:
    """The recorder alone (no Zenoh, no publisher): how many seconds of the x1 load it writes
    per wall second, at what CPU. This is the logger's own capacity, free of what two shared
    cores leave it in the end-to-end levels."""
    from services.logger.recorder import Recorder, RecorderSettings
    from services.logger.samplequeue import Sample

    frames = [base64.b64encode(p.read_bytes()) for p in sorted(frames_dir.glob("*.jpg"))]
    one_second: list[tuple[str, str, bytes]] = []  # the x1 mix, in order, for one second
    for i in range(int(FPS)):
        for cam in CAMERAS:
            payload = (
                b'{"timestamp":{"sec":1,"nsec":%d},"frame_id":"camera_%s","data":"'
                % (i, cam.encode())
                + frames[i % len(frames)]
                + b'","format":"jpeg","sequence":%d}' % i
            )
            one_second.append(
                (
                    f"seapick/rov1/camera/{cam}/image",
                    "application/json;foxglove.CompressedImage",
                    payload,
                )
            )
    now = time.time_ns()
    for rel, hz in TELEMETRY_HZ.items():
        payload, enc = _telemetry_payload(rel, now, 0)
        one_second += [(f"seapick/rov1/{rel}", enc, payload)] * int(hz)
    for svc in HEALTH_SERVICES:
        one_second.append(
            (
                f"seapick/rov1/{svc}/health",
                encoding_of(Health),
                encode(Health(stamp_ns=now, service=svc, state="ok")),
            )
        )
    tmp = Path(tempfile.mkdtemp(prefix="seapick-bench-logger-"))
    r = Recorder(RecorderSettings(directory=tmp, vehicle="rov1", pre_roll_s=0.0))
    r.start()
    time.sleep(0.3)
    total = int(seconds_of_load) * len(one_second)
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(int(seconds_of_load)):
        for key, enc, payload in one_second:
            r.queue.push(Sample(key, enc, payload, time.time_ns()))
        while r.queue.fill() > 0.25:
            time.sleep(0.001)
    while r.status().messages < total:
        time.sleep(0.002)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    dropped = r.status().dropped_queue
    r.stop(timeout_s=10)
    shutil.rmtree(tmp, ignore_errors=True)
    return {
        "multiple": seconds_of_load / wall,
        "cpu_per_x1": cpu / seconds_of_load,
        "cores_flat_out": cpu / wall,
        "dropped": dropped,
    }


def bench_replay(seconds: float) -> dict:
    """Replay a synthetic log (100 Hz telemetry + 10 Hz 50 kB frames) at rate 1; drift at a subscriber."""
    from services.logger.channels import ChannelCatalog
    from services.logger.divefiles import PartSettings, PartWriter
    from services.logger.samplequeue import Sample
    from shared.messages import CompressedImage

    tmp = Path(tempfile.mkdtemp(prefix="seapick-bench-replay-"))
    path = tmp / "replay.mcap"
    w = PartWriter(path, PartSettings(), ChannelCatalog(), {}, (), time.time_ns(), {})
    t0 = time.time_ns()
    blob = os.urandom(50_000)
    for i in range(int(seconds * 100)):
        t = t0 + i * 10_000_000
        w.write(
            Sample(
                "seapick/rov1/vehicle/telemetry",
                encoding_of(VehicleTelemetry),
                encode(VehicleTelemetry(stamp_ns=t, depth_m=float(i))),
                t,
            )
        )
        if i % 10 == 0:
            w.write(
                Sample(
                    "seapick/rov1/camera/top/image",
                    encoding_of(CompressedImage),
                    encode(
                        CompressedImage(
                            timestamp=Time.from_ns(t),
                            frame_id="c",
                            data=blob,
                            format="jpeg",
                            sequence=i,
                        )
                    ),
                    t + 3_000_000,
                )
            )
    w.close()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    got: list[tuple[int, float]] = []
    lock = threading.Lock()

    def on_sample(s) -> None:
        t = time.monotonic_ns()
        with lock:
            got.append((t, json.loads(s.payload.to_bytes())["depth_m"]))

    sub_session = zenoh.open(ZenohSettings(connect=(endpoint,)).to_config())
    sub = sub_session.declare_subscriber("seapick/rov1/vehicle/telemetry", on_sample)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    stats = tmp / "stats.json"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "replay",
            str(path),
            "--connect",
            endpoint,
            "--no-keys",
            "--no-progress",
            "--stats",
            str(stats),
        ],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=seconds * 2 + 60,
    )
    time.sleep(0.3)
    sub.undeclare()
    sub_session.close()
    router.close()
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    t_rx = np.array([t for t, _ in got], float)
    t_log = np.array([d * 10_000_000 for _, d in got], float)  # message i was logged at i x 10 ms
    err = ((t_rx - t_rx[0]) - (t_log - t_log[0])) / 1e6
    err -= np.median(err[: max(1, len(err) // 10)])
    n = max(1, len(err) // 10)
    late = json.loads(stats.read_text())["lateness_ms"]
    shutil.rmtree(tmp, ignore_errors=True)
    return {
        "seconds": seconds,
        "messages": len(got),
        "drift_ms": float(np.median(err[-n:])),
        "abs_err_median_ms": float(np.median(np.abs(err))),
        "abs_err_p99_ms": float(np.percentile(np.abs(err), 99)),
        "lateness": late,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="seconds per load level")
    ap.add_argument(
        "--max-load",
        type=float,
        default=20.0,
        help="highest multiple to try (0: only the replay figures)",
    )
    ap.add_argument(
        "--replay-s", type=float, default=30.0, help="length of the replay drift test (0: skip)"
    )
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--publish", help=argparse.SUPPRESS)
    ap.add_argument("--load", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--frames", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.publish:
        publish(args.publish, args.load, args.seconds, args.frames)
        return 0
    frames_tmp = Path(tempfile.mkdtemp(prefix="seapick-bench-frames-"))
    args.frames_cache = str(make_frames(frames_tmp))
    try:
        return report(args)
    finally:
        shutil.rmtree(frames_tmp, ignore_errors=True)


def report(args) -> int:
    if args.max_load < 1:
        return report_replay(args)
    results = bench_logging(args)
    w = bench_writer(Path(args.frames_cache))
    print(
        f"\nrecorder alone (in one process, no transport): wrote {w['multiple']:.1f} s of the x1 load per "
        f"second on the {w['cores_flat_out']:.2f} cores it got; {w['cpu_per_x1']:.3f} CPU s per second "
        f"of x1 load, i.e. x{1 / w['cpu_per_x1']:.0f} per CPU core; dropped {w['dropped']}"
    )
    base = results[0] if results else None
    sustained = max(
        (r["load"] for r in results if not r["lost"] and r["reached"] >= 0.95), default=0
    )
    if base:
        print(
            f"\nx1: dropped {base['lost']} (target 0), logger CPU {base['cpu_cores']:.2f} cores "
            f"(target <= 1), {base['mib_s']:.1f} MiB/s to disk"
        )
        print(
            f"highest load sustained end to end with no drop: x{sustained:g} (target >= 10x); "
            f"ratio to target {sustained / 10:.2f}"
        )
        last = results[-1]
        if not last["lost"] and last["reached"] < 0.95:
            print(
                f"  (stopped at x{last['load']:g}: the publisher reached only {last['reached']:.0%} of "
                f"its rate on this machine; the logger lost nothing of what it sent)"
            )
        print(
            f"load x10 needs {10 * w['cpu_per_x1']:.2f} CPU cores by the recorder-alone figure "
            f"(target: x10 sustained; the recorder's own capacity is x{1 / w['cpu_per_x1']:.0f} per core)"
        )
    return report_replay(args)


def report_replay(args) -> int:
    if args.replay_s > 0:
        r = bench_replay(args.replay_s)
        print(
            f"\nreplay of {r['seconds']:g} s at rate 1 ({r['messages']} telemetry messages at a subscriber): "
            f"drift {r['drift_ms']:+.3f} ms (target |drift| <= 1 ms), |error| median "
            f"{r['abs_err_median_ms']:.3f} ms, p99 {r['abs_err_p99_ms']:.3f} ms; replayer lateness "
            f"median {r['lateness']['median']:.3f} ms, p99 {r['lateness']['p99']:.3f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
