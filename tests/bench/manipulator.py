"""Benchmark: manipulator command request -> first setpoint frame on the serial line.

    .venv/bin/python tests/bench/manipulator.py [--n 200]

The manipulator service runs as a real process on the wall clock; this script plays the
pneumatic driver behind a real pty (the simulated firmware: handshake, READBACKs at 100 Hz) and
the vehicle (depth on the bus). Each trial waits until the arm holds still, sends a goto of a
few mm through the bus, and timestamps the first SETPOINTS frame whose values differ from the
hold. Prints p50/p99 (target: p99 <= 5 ms) and, for reference, the service's own part: planning
and encoding the frame in-process.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tty
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from services.manipulator import PARAMS  # noqa: E402
from services.manipulator.driver import DriverSession  # noqa: E402
from services.manipulator.service import build_controller  # noqa: E402
from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.messages import ArmGoto, VehicleTelemetry  # noqa: E402
from shared.messages.arm import FrameParser, MsgType, decode_setpoints, encode_frame  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.runtime.service import Common  # noqa: E402
from shared.topics import topic  # noqa: E402
from sim.pneumatic.firmware import DriverFirmware  # noqa: E402

GOTO = topic("manipulator/cmd/goto")
STATE = topic("manipulator/state")
TELEMETRY = topic("vehicle/telemetry")
POINTS = ([0.05, 0.0, -0.29], [0.05, 0.005, -0.29])


class Driver(threading.Thread):
    """The driver's side of a pty: the simulated firmware, plus a log of SETPOINTS arrivals."""

    def __init__(self, link: str) -> None:
        super().__init__(daemon=True)
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave = slave
        os.symlink(os.ttyname(slave), link)
        self.fw = DriverFirmware(now_s=time.monotonic())
        self.parser = FrameParser()
        self.lock = threading.Condition()
        self.frames: list[tuple[float, list[float]]] = []
        self.stop = threading.Event()

    def run(self) -> None:
        next_rb = time.monotonic()
        while not self.stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.001)
            now = time.monotonic()
            if ready:
                data = os.read(self.master, 4096)
                t = time.perf_counter()
                for f in self.parser.feed(data):
                    if f.type == MsgType.SETPOINTS:
                        with self.lock:
                            self.frames.append((t, decode_setpoints(f.payload)))
                            del self.frames[:-200]
                            self.lock.notify_all()
                    for reply in self.fw.receive(encode_frame(f.type, f.seq, f.payload), now):
                        os.write(self.master, reply)
            self.fw.step(now)
            if now >= next_rb:
                next_rb = now + 0.01
                os.write(self.master, self.fw.readback_frame())

    def first_change_after(self, t0: float, hold: list[float], timeout: float = 1.0) -> float:
        deadline = time.perf_counter() + timeout
        with self.lock:  # waiting on the condition leaves the GIL to the driver thread
            while time.perf_counter() < deadline:
                for t, values in self.frames:
                    if (
                        t >= t0
                        and max(abs(a - b) for a, b in zip(values, hold, strict=True)) > 50.0
                    ):
                        return t
                self.lock.wait(0.05)
        raise TimeoutError("no changed setpoint frame after the command")

    def last_values(self) -> list[float]:
        with self.lock:
            return self.frames[-1][1]


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def in_process(n: int) -> list[float]:
    """The service's own part: plan the goto and encode the first frame (no I/O)."""
    ctrl = build_controller(PARAMS.defaults())
    ctrl.set_link("connected")
    session = DriverSession()
    out = []
    for i in range(n):
        now = float(i)
        ctrl.set_depth(10.0, now)
        t0 = time.perf_counter()
        ctrl.goto(POINTS[i % 2], 0.1, now)
        session.setpoints(ctrl.gauge_pa)
        out.append(time.perf_counter() - t0)
        ctrl.tick(now + 0.5)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    args = ap.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    work = Path(tempfile.mkdtemp(prefix="seapick-bench-manip-"))
    link = str(work / "pneumatic")
    driver = Driver(link)
    driver.start()
    common = Common(vehicle="bench", zenoh=ZenohSettings(connect=(endpoint,)))
    spec = {
        "module": "services.manipulator",
        "instance": "manipulator",
        "config": {"port": link},
        "common": common.to_json(),
    }
    env = dict(os.environ, SEAPICK_ZENOH_CONNECT=endpoint, PYTHONPATH=str(REPO))
    log = open(work / "manipulator.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared.runtime.child", json.dumps(spec)],
        env=env,
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    bus = Bus.open("bench", "bench", ZenohSettings(connect=(endpoint,)))
    state = {}
    bus.subscribe(STATE, lambda s: state.__setitem__("s", s))
    stop = threading.Event()

    def depth() -> None:
        while not stop.wait(0.05):
            bus.publish(TELEMETRY, VehicleTelemetry(depth_m=10.0))

    threading.Thread(target=depth, daemon=True).start()
    latencies = []
    try:
        deadline = time.monotonic() + 30
        while not (state.get("s") and state["s"].motion_allowed):
            if time.monotonic() > deadline:
                raise SystemExit(f"manipulator not ready: {state.get('s')}")
            time.sleep(0.05)
        for i in range(args.n + 5):
            while state["s"].motion not in ("at_target", "vented") or state["s"].command_id != i:
                time.sleep(0.002)
            time.sleep(0.03)  # a couple of hold frames
            hold = driver.last_values()
            t0 = time.perf_counter()
            bus.request(GOTO, ArmGoto(point_m=POINTS[i % 2], speed_m_s=0.1), timeout=5)
            t1 = driver.first_change_after(t0, hold)
            if i >= 5:  # warm-up
                latencies.append(t1 - t0)
    finally:
        stop.set()
        driver.stop.set()
        proc.terminate()
        proc.wait(5)
        bus.close()
        router.close()
    ms = [x * 1e3 for x in latencies]
    core = [x * 1e3 for x in in_process(args.n)]
    p50, p99 = statistics.median(ms), percentile(ms, 99)
    load = os.getloadavg()[0]
    print(
        f"command request -> first setpoint frame on the pty ({len(ms)} gotos, service process; "
        f"load average {load:.1f} on {os.cpu_count()} cores):"
    )
    print(
        f"  p50 {p50:.2f} ms   p99 {p99:.2f} ms   max {max(ms):.2f} ms   (target p99 <= 5 ms: "
        f"{'ok' if p99 <= 5.0 else 'MISSED'}, p99/target = {p99 / 5.0:.2f})"
    )
    print(
        f"  of which planning + frame encoding in-process: p50 {statistics.median(core):.2f} ms "
        f"p99 {percentile(core, 99):.2f} ms ({statistics.median(core) / p50:.0%} of the p50)"
    )
    return 0 if p99 <= 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
