"""Benchmark: vehicle command request -> MAVLink message on the wire, and request -> reply.

    .venv/bin/python tests/bench/vehicle_commands.py [--n 300]

The vehicle service runs as its own process (wall clock) on a UDP link to a scripted MAVLink
peer in this process that answers COMMAND_LONG with an accepted COMMAND_ACK at once. Prints
p50/p99 in ms of:
  set_mode   request -> COMMAND_LONG on the wire; request -> reply (confirmed by the ACK)
  hold_depth request -> SET_POSITION_TARGET_GLOBAL_INT on the wire; request -> reply
  move       request -> the first MANUAL_CONTROL carrying it (waits for the 25 Hz tick: <= 40 ms)
(ArduSub is added to this by its own loop, ~2.5 ms at 400 Hz, not measured here.)
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.messages.vehicle import HoldDepthRequest, MoveRequest, SetModeRequest  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from shared.topics import topic  # noqa: E402
from tests.foundation.stack import spawn_component, stop, wait_for  # noqa: E402
from tests.vehicle.peer import UdpPeer  # noqa: E402

ALT_HOLD = 2


def percentiles(samples: list[float]) -> str:
    s = sorted(samples)
    p99 = s[min(len(s) - 1, int(round(0.99 * (len(s) - 1))))]
    return f"p50 {statistics.median(s) * 1e3:7.2f} ms   p99 {p99 * 1e3:7.2f} ms   (n={len(s)})"


def first_frame_after(peer: UdpPeer, name: str, since: float, match, timeout: float = 1.0) -> float:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with peer._lock:
            for t, m in peer.received:
                if t >= since and m.get_type() == name and match(m):
                    return t
        time.sleep(0.0005)
    raise TimeoutError(f"no {name} on the wire")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    args = ap.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, SEAPICK_ZENOH_CONNECT=endpoint, PYTHONPATH=str(REPO))
    peer = UdpPeer()
    peer.heartbeat = (True, ALT_HOLD, 4)
    peer.answer_acks = True
    proc = spawn_component(
        "services.vehicle",
        "vehicle",
        endpoint,
        env,
        {"mavlink": peer.endpoint, "publish_mavlink": False},
    )
    bus = Bus.open("rov1", "bench", ZenohSettings(connect=(endpoint,)))
    try:
        wait_for(lambda: peer.frames("HEARTBEAT"), 20, what="the service on the link")
        time.sleep(1.5)  # connected, streams asked
        wire: dict[str, list[float]] = {"set_mode": [], "hold_depth": [], "move": []}
        reply: dict[str, list[float]] = {"set_mode": [], "hold_depth": []}
        modes = ("STABILIZE", "MANUAL")
        for i in range(args.n):
            mode = modes[i % 2]
            t0 = time.monotonic()
            bus.request(topic("vehicle/cmd/set_mode"), SetModeRequest(mode=mode), timeout=5.0)
            reply["set_mode"].append(time.monotonic() - t0)
            number = 0 if mode == "STABILIZE" else 19
            wire["set_mode"].append(
                first_frame_after(
                    peer, "COMMAND_LONG", t0, lambda m, n=number: m.command == 176 and m.param2 == n
                )
                - t0
            )
        bus.request(topic("vehicle/cmd/set_mode"), SetModeRequest(mode="ALT_HOLD"), timeout=5.0)
        for i in range(args.n):
            depth = 1.0 + (i % 40) * 0.1
            t0 = time.monotonic()
            bus.request(
                topic("vehicle/cmd/hold_depth"), HoldDepthRequest(depth_m=depth), timeout=5.0
            )
            reply["hold_depth"].append(time.monotonic() - t0)
            wire["hold_depth"].append(
                first_frame_after(
                    peer,
                    "SET_POSITION_TARGET_GLOBAL_INT",
                    t0,
                    lambda m, d=depth: abs(m.alt + d) < 1e-4,
                )
                - t0
            )
        for i in range(max(args.n // 5, 20)):
            x = 100 + (i % 50) * 10
            time.sleep(random.uniform(0.0, 0.04))  # requests come at any phase of the tick
            t0 = time.monotonic()
            th = threading.Thread(
                target=bus.request,
                args=(topic("vehicle/cmd/move"), MoveRequest(x=x, duration_s=0.05)),
                kwargs={"timeout": 5.0},
            )
            th.start()
            wire["move"].append(
                first_frame_after(peer, "MANUAL_CONTROL", t0, lambda m, v=x: m.x == v) - t0
            )
            th.join()
        print("vehicle command latency (service process <-> UDP peer, wall clock)")
        for name in ("set_mode", "hold_depth"):
            print(f"  {name:10s} request -> wire   {percentiles(wire[name])}")
            print(f"  {name:10s} request -> reply  {percentiles(reply[name])}")
        print(
            f"  {'move':10s} request -> wire   {percentiles(wire['move'])}  (25 Hz MANUAL_CONTROL tick)"
        )
        ratio = statistics.median(reply["set_mode"]) / statistics.median(wire["set_mode"])
        print(f"  set_mode reply/wire median ratio {ratio:.2f}")
    finally:
        bus.close()
        stop(proc)
        peer.close()
        router.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
