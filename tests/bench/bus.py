"""Benchmark: command round trip between two processes, seapick bus vs raw zenoh-python.

    .venv/bin/python tests/bench/bus.py [--n 3000]

Prints median and p99 of both, their ratio (target: bus median <= 1.2x raw; p99 <= 2 ms on
loopback), then the same while a 200 KB frame stream runs at 60 fps (target: command p99 still
<= 2 ms). The server side is a real service loop (asyncio, loop-dispatched handler), as in
every seapick service.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.messages import Accepted, CompressedImage, Time  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.topics import Topic  # noqa: E402
from tests.components.messages import Ping  # noqa: E402

PING = Topic("bench/ping", Ping, kind="command", qos="command", reply=Accepted, publisher="bench")
RAW_KEY = "bench_raw/ping"
VIDEO = Topic("bench/video", CompressedImage, qos="video", publisher="bench")


def serve(endpoint: str) -> None:
    async def main() -> None:
        bus = Bus.open(
            "bench", "server", ZenohSettings(connect=(endpoint,)), loop=asyncio.get_running_loop()
        )
        bus.serve(PING, lambda req: Accepted(detail=req.text))
        raw = bus.session.declare_queryable(
            RAW_KEY, lambda q: (q.reply(q.key_expr, b'{"detail":"x"}'), q.drop())
        )
        frames = [0]
        bus.subscribe(VIDEO, lambda m: frames.__setitem__(0, frames[0] + 1), latest=True)
        print("ready", flush=True)
        while True:
            await asyncio.sleep(1)
        raw.undeclare()

    asyncio.run(main())


def video(endpoint: str, fps: float, size: int) -> None:
    bus = Bus.open("bench", "camera", ZenohSettings(connect=(endpoint,)))
    data = os.urandom(size)
    period = 1.0 / fps
    n = 0
    next_t = time.monotonic()
    print("ready", flush=True)
    while True:
        bus.publish(
            VIDEO,
            CompressedImage(
                timestamp=Time.from_ns(time.time_ns()),
                frame_id="cam",
                data=data,
                format="jpeg",
                sequence=n,
            ),
        )
        n += 1
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))


def measure(fn, n: int) -> list[float]:
    for _ in range(200):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def stats(samples: list[float]) -> tuple[float, float]:
    s = sorted(samples)
    return statistics.median(s) * 1e3, s[int(0.99 * (len(s) - 1))] * 1e3


def spawn(*args: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, __file__, *args], stdout=subprocess.PIPE, text=True, cwd=REPO
    )
    assert p.stdout.readline().strip() == "ready"
    return p


def run_round(bus: Bus, session: zenoh.Session, n: int) -> dict[str, tuple[float, float]]:
    def raw() -> None:
        for r in session.get(RAW_KEY, payload=b'{"text":"x"}', timeout=2.0):
            assert r.ok is not None

    def typed() -> None:
        bus.request(PING, Ping(text="x"))

    # Interleave to share any background drift fairly.
    raw_s, bus_s = [], []
    for _ in range(4):
        raw_s += measure(raw, n // 4)
        bus_s += measure(typed, n // 4)
    return {"raw": stats(raw_s), "bus": stats(bus_s)}


def report(title: str, r: dict[str, tuple[float, float]]) -> None:
    (rm, rp), (bm, bp) = r["raw"], r["bus"]
    print(f"\n{title}")
    print(f"  raw zenoh-python : median {rm:.3f} ms  p99 {rp:.3f} ms")
    print(f"  seapick bus      : median {bm:.3f} ms  p99 {bp:.3f} ms")
    print(f"  ratio bus/raw    : median {bm / rm:.2f}x (target <= 1.2x)   p99 {bp / rp:.2f}x")
    print(f"  bus p99 <= 2 ms  : {'yes' if bp <= 2.0 else 'NO'}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--serve")
    ap.add_argument("--video")
    args = ap.parse_args()
    if args.serve:
        return serve(args.serve)
    if args.video:
        return video(args.video, 60.0, 200_000)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    server = spawn("--serve", endpoint)
    bus = Bus.open("bench", "client", ZenohSettings(connect=(endpoint,)))
    time.sleep(0.5)
    try:
        report("command round trip, idle", run_round(bus, bus.session, args.n))
        cam = spawn("--video", endpoint)
        time.sleep(1.0)
        try:
            report(
                "command round trip, with a 200 KB x 60 fps frame stream",
                run_round(bus, bus.session, args.n),
            )
        finally:
            cam.kill()
    finally:
        server.kill()
        bus.close()
        router.close()


if __name__ == "__main__":
    main()
