"""Benchmark: stick event -> MANUAL_CONTROL leaving the vehicle service (p50/p99).

Real processes on a real bus: a teleop station (tests.teleop.vpad_teleop: the product with a
simulated gamepad inside SDL) and the vehicle service, whose MAVLink goes to a UDP peer here
that plays the autopilot (HEARTBEATs) and timestamps every MANUAL_CONTROL it receives. Each
sample moves the stick to a new value at a random phase of the 25 Hz stream; the latency is
from the moment SDL got the new value (CLOCK_MONOTONIC, shared by the processes) to the first
MANUAL_CONTROL carrying it. Also measured: the teleop part alone (stick -> vehicle/manual).

    .venv/bin/python tests/bench/teleop.py [--samples 200]

Target: p99 <= 10 ms, which needs the vehicle service to send MANUAL_CONTROL on change as well
as at its constant 25 Hz (a stream alone gives up to 40 ms).
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
from pymavlink.dialects.v20 import ardupilotmega as mavlink

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.topics import topic  # noqa: E402
from tests.foundation.stack import spawn_component, stop, wait_for  # noqa: E402
from tests.teleop.vpad_teleop import VPAD, VPadCommand  # noqa: E402

TARGET_P99_MS = 10.0


class Autopilot:
    """A UDP peer that looks like ArduSub to the vehicle service and records MANUAL_CONTROL."""

    def __init__(self) -> None:
        self.port = free_port()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.settimeout(0.02)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rx = mavlink.MAVLink(None)
        self.manual: list[tuple[float, int]] = []  # (monotonic, x)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        peer = None
        next_hb = 0.0
        while not self._stop.is_set():
            try:
                data, peer = self.sock.recvfrom(65536)
                now = time.monotonic()
                for m in self.rx.parse_buffer(data) or []:
                    if m.get_type() == "MANUAL_CONTROL":
                        with self.lock:
                            self.manual.append((now, m.x))
            except TimeoutError:
                pass
            if peer is not None and time.monotonic() >= next_hb:
                next_hb = time.monotonic() + 1.0
                hb = mavlink.MAVLink_heartbeat_message(
                    12, 3, 209, 19, 4, 3
                )  # armed, MANUAL, active
                self.sock.sendto(hb.pack(self.mav), peer)

    def first_after(self, t: float, x: int) -> float | None:
        with self.lock:
            return next((ts for ts, v in self.manual if ts >= t and v == x), None)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(1)
        self.sock.close()


def percentiles(values: list[float]) -> tuple[float, float, float]:
    a = np.asarray(values) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--poll-hz", type=float, default=250.0, help="teleop input poll rate")
    args = ap.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, PYTHONPATH=str(REPO))
    ap_peer = Autopilot()
    vehicle = spawn_component(
        "services.vehicle",
        "vehicle",
        endpoint,
        env,
        {"mavlink": f"udpout:127.0.0.1:{ap_peer.port}", "publish_mavlink": False},
    )
    teleop = spawn_component(
        "tests.teleop.vpad_teleop",
        "teleop-bench",
        endpoint,
        env,
        {
            "station": "bench",
            "page": False,
            "lease_timeout_s": 0.5,
            "gain": 1.0,
            "poll_hz": args.poll_hz,
        },
    )
    bus = Bus.open("rov1", "bench", ZenohSettings(connect=(endpoint,)))
    published: list[tuple[float, int]] = []
    bus.subscribe(topic("vehicle/manual"), lambda m: published.append((time.monotonic(), m.x)))
    try:
        wait_for(
            lambda: ap_peer.manual, 30, interval=0.1, what="MANUAL_CONTROL from the vehicle service"
        )

        def pad(**axes: float) -> float:
            reply = bus.request(VPAD, VPadCommand(axes=axes), timeout=5.0, station="bench")
            return float(reply.detail)  # the monotonic time the pad took the value

        wait_for(lambda: _answers(pad), 30, interval=0.1, what="the teleop station")
        wait_for(lambda: published, 10, what="teleop holding the lease and streaming")
        # stream rate while idle
        t = time.monotonic()
        time.sleep(1.0)
        with ap_peer.lock:
            idle = [ts for ts, _ in ap_peer.manual if ts >= t]
        stream_hz = len(idle) / 1.0
        rng = random.Random(1)
        stick_to_control: list[float] = []
        stick_to_bus: list[float] = []
        missed = 0
        values = [-1.0, -0.6]  # full and part ahead: x = 1000, then the shaped value
        prev = 0
        for i in range(args.samples):
            v = values[i % 2]
            t_event = pad(lefty=v)
            want = wait_for(
                lambda t=t_event, old=prev: _new_x(published, t, old),
                2.0,
                what="the new stick value",
            )
            prev = want
            t_ctl = None
            deadline = time.monotonic() + 0.5
            while t_ctl is None and time.monotonic() < deadline:
                t_ctl = ap_peer.first_after(t_event, want)
                time.sleep(0.002)
            t_bus = next((ts for ts, x in published if ts >= t_event and x == want), None)
            if t_ctl is None:
                missed += 1
            else:
                stick_to_control.append(t_ctl - t_event)
            if t_bus is not None:
                stick_to_bus.append(t_bus - t_event)
            time.sleep(rng.uniform(0.045, 0.12))  # a random phase of the 40 ms stream
        p50, p99, worst = percentiles(stick_to_control)
        b50, b99, bworst = percentiles(stick_to_bus)
        print(
            f"teleop -> vehicle service -> MAVLink, {len(stick_to_control)} stick events ({missed} missed)"
        )
        print(
            f"  stick -> vehicle/manual (teleop alone):   p50 {b50:6.2f} ms  p99 {b99:6.2f} ms  max {bworst:6.2f} ms"
        )
        print(
            f"  stick -> MANUAL_CONTROL (end to end):     p50 {p50:6.2f} ms  p99 {p99:6.2f} ms  max {worst:6.2f} ms"
        )
        print(f"  MANUAL_CONTROL stream while idle: {stream_hz:.1f} Hz")
        print(
            f"  p99 / target ({TARGET_P99_MS:g} ms): {p99 / TARGET_P99_MS:.2f}  teleop share of p50: {b50 / p50:.2f}"
        )
        return 0
    finally:
        bus.close()
        stop(teleop)
        stop(vehicle)
        ap_peer.close()
        router.close()


def _new_x(published: list[tuple[float, int]], since: float, old: int) -> int | None:
    """The first surge published after ``since`` that differs from the previous one."""
    return next((x for ts, x in list(published) if ts >= since and x > 0 and x != old), None)


def _answers(pad) -> bool:
    try:
        pad()
        return True
    except Exception:
        return False


if __name__ == "__main__":
    sys.exit(main())
