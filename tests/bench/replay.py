"""Benchmark: ``seapick replay`` lateness at --rate 1, 2, 5 and 10 on a log with both cameras.

    .venv/bin/python tests/bench/replay.py [--seconds 20] [--rates 1 2 5 10] [--fps 30]

Writes a synthetic dive log (what a recorded dive holds: two 1280 x 720 JPEG camera streams at
``--fps`` and all the telemetry of tests/bench/logger.py, sim/clock at 100 Hz, MAVLink at
120 Hz), then replays it into a Zenoh router (Python, this process) with a subscriber on
``seapick/**`` once per rate, each a real ``seapick replay`` process. Prints per rate what the
replayer measured itself (lateness = publish time - due time: median, p99, max in ms) and how
many messages the subscriber got. Goal (issue 19): p99 <= 5 ms at every rate.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from services.logger.channels import ChannelCatalog  # noqa: E402
from services.logger.divefiles import PartSettings, PartWriter  # noqa: E402
from services.logger.samplequeue import Sample  # noqa: E402
from shared.bus import ZenohSettings  # noqa: E402
from shared.messages import CompressedImage, Time, encode, encoding_of  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from tests.bench.logger import CAMERAS, TELEMETRY_HZ, _telemetry_payload  # noqa: E402
from tests.logger.dive import jpeg  # noqa: E402

NS = 1_000_000_000


def write_log(path: Path, seconds: float, fps: float) -> int:
    """A dive log of ``seconds``: both cameras' frames and the telemetry, in log time order."""
    frames = [jpeg(1280, 720, i, quality=85) for i in range(6)]
    events: list[tuple[int, str, bytes, str]] = []
    t0 = time.time_ns()
    for rel, hz in TELEMETRY_HZ.items():
        for n in range(int(seconds * hz)):
            t = t0 + int(n * NS / hz)
            data, encoding = _telemetry_payload(rel, t, n)
            events.append((t, f"seapick/rov1/{rel}", data, encoding))
    for k, cam in enumerate(CAMERAS):
        for n in range(int(seconds * fps)):
            t = t0 + int(n * NS / fps) + k * 3_000_000
            img = CompressedImage(
                timestamp=Time.from_ns(t),
                frame_id=f"camera_{cam}",
                data=frames[(n + k) % len(frames)],
                format="jpeg",
                sequence=n,
            )
            events.append(
                (t, f"seapick/rov1/camera/{cam}/image", encode(img), encoding_of(CompressedImage))
            )
    events.sort(key=lambda e: e[0])
    w = PartWriter(path, PartSettings(), ChannelCatalog(), {}, (), t0, {})
    for t, key, data, encoding in events:
        w.write(Sample(key, encoding, data, t))
    w.close()
    return len(events)


def replay(path: Path, endpoint: str, rate: float, stats: Path, seconds: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    args = [sys.executable, "-m", "shared.cli", "replay", str(path), "--rate", f"{rate:g}"]
    args += ["--connect", endpoint, "--no-keys", "--no-progress", "--stats", str(stats)]
    out = subprocess.run(
        args,
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=seconds / rate * 3 + 120,
    )
    if out.returncode != 0:
        raise RuntimeError(f"replay at rate {rate:g} failed: {out.stderr.strip()}")
    return json.loads(stats.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of the log (s)")
    ap.add_argument("--rates", type=float, nargs="+", default=[1.0, 2.0, 5.0, 10.0])
    ap.add_argument("--fps", type=float, default=30.0, help="frames per second per camera")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="seapick-bench-replay-") as tmp:
        path = Path(tmp) / "dive.mcap"
        n = write_log(path, args.seconds, args.fps)
        size_mib = path.stat().st_size / (1 << 20)
        print(
            f"log: {args.seconds:g} s, {n} messages, {size_mib:.1f} MiB (2 cameras, {args.fps:g} fps)"
        )
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
        got = [0]
        lock = threading.Lock()

        def on_sample(_s) -> None:
            with lock:
                got[0] += 1

        sub = router.declare_subscriber("seapick/**", on_sample)
        print(
            f"{'rate':>5} {'published':>9} {'received':>8} {'median ms':>10} {'p99 ms':>8} {'max ms':>8}"
        )
        worst = 0.0
        try:
            for rate in args.rates:
                with lock:
                    got[0] = 0
                s = replay(path, endpoint, rate, Path(tmp) / f"stats-{rate:g}.json", args.seconds)
                time.sleep(0.5)
                late = s["lateness_ms"]
                worst = max(worst, late["p99"])
                print(
                    f"{rate:5g} {s['published']:9d} {got[0]:8d} {late['median']:10.3f} "
                    f"{late['p99']:8.3f} {late['max']:8.3f}",
                    flush=True,
                )
        finally:
            sub.undeclare()
            router.close()
    print(f"worst p99 {worst:.3f} ms (goal <= 5 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
