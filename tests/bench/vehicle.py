"""Benchmarks of the vehicle: ``python tests/bench/vehicle.py`` prints figures and ratios.

One function per figure. Sim part (sim/vehicle): the real-time factor of the physics alone, of
the whole simulated vehicle (physics + sensors + ArduSub in depth hold) and of the same with its
MAVLink telemetry packed at the default rates, all headless. Service part (services/vehicle):
command request -> MAVLink message on the wire, and -> reply, p50/p99 (``command_latency``: the
service as its own process on a UDP link to a scripted peer that ACKs at once; wall clock).
"""

from __future__ import annotations

import os
import random
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from sim.vehicle import modes  # noqa: E402
from sim.vehicle.gcs import Gcs  # noqa: E402
from sim.vehicle.physics import BodyState, RovPhysics  # noqa: E402
from sim.vehicle.simulator import SimSettings, VehicleSim, uniform_environment  # noqa: E402

TARGET_RTF = 1000.0
ALT_HOLD = 2


def _best_of(runs: int, fn) -> float:
    return max(fn() for _ in range(runs))


# CPU time of this process: other processes on a shared machine do not count against us.
clock = time.process_time


def physics_rtf(sim_seconds: float = 300.0, rate_hz: float = 50.0) -> float:
    """Sim seconds per wall second of RovPhysics.step alone."""
    dt = 1.0 / rate_hz
    commands = [0.4, 0.2, 0.4, 0.2, -0.1, -0.1]

    def once() -> float:
        ph = RovPhysics(state=BodyState(down_m=5.0))
        ph.set_environment((0.2, 0.1, 0.0), 10.0)
        n = int(sim_seconds * rate_hz)
        t = clock()
        for _ in range(n):
            ph.step(dt, commands)
        return sim_seconds / (clock() - t)

    return _best_of(3, once)


def _diving_sim(rate_hz: float) -> VehicleSim:
    sim = VehicleSim(
        0.0, SimSettings(physics_rate_hz=rate_hz), uniform_environment((0.2, 0.1, 0.0), 10.0)
    )
    sim.params.set("FS_GCS_ENABLE", 0)
    sim.params.set("RC_OVERRIDE_TIME", 0)  # the stick input below never times out
    sim.step_to(1.5)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    ap.manual_control(255, 300, 0, 500, 100)  # surge and turn while holding depth
    ap.set_depth_target(-5.0)
    return sim


def simulator_rtf(sim_seconds: float = 300.0, rate_hz: float = 50.0) -> float:
    """Sim seconds per wall second of the whole simulated vehicle (physics, sensors, ArduSub)."""

    def once() -> float:
        sim = _diving_sim(rate_hz)
        t = clock()
        sim.step_to(sim.t + sim_seconds)
        return sim_seconds / (clock() - t)

    return _best_of(3, once)


def simulator_with_telemetry_rtf(
    sim_seconds: float = 120.0, rate_hz: float = 50.0, tick_s: float = 0.02
) -> float:
    """As simulator_rtf, plus one MAVLink channel at the default stream rates, packed every
    ``tick_s`` of sim time (as SimVehicle does): the cost of speaking MAVLink."""

    def once() -> float:
        sim = _diving_sim(rate_hz)
        gcs = Gcs(sim)
        sent = []
        gcs.add_channel("bench", sent.append)
        t = clock()
        end = sim.t + sim_seconds
        while sim.t < end:
            sim.step_to(sim.t + tick_s)
            gcs.tick()
        return sim_seconds / (clock() - t)

    return _best_of(3, once)


def _first_frame_after(peer, name: str, since: float, match, timeout: float = 2.0) -> float:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with peer._lock:
            for t, m in peer.received:
                if t >= since and m.get_type() == name and match(m):
                    return t
        time.sleep(0.0005)
    raise TimeoutError(f"no {name} on the wire")


def command_latency(n: int = 300) -> dict[str, list[float]]:
    """Wall seconds from a vehicle command request to its MAVLink message on the wire, and to
    the reply: set_mode (COMMAND_LONG, replied on the ACK), hold_depth (the first
    SET_POSITION_TARGET_GLOBAL_INT, replied at once), move (the first MANUAL_CONTROL carrying it:
    the 25 Hz tick, requests at a random phase)."""
    import zenoh

    from shared.bus import Bus, ZenohSettings
    from shared.messages.vehicle import HoldDepthRequest, MoveRequest, SetModeRequest
    from shared.runtime.launchfile import free_port
    from shared.topics import topic
    from tests.foundation.stack import spawn_component, stop, wait_for
    from tests.vehicle.peer import UdpPeer

    repo = Path(__file__).resolve().parents[2]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, SEAPICK_ZENOH_CONNECT=endpoint, PYTHONPATH=str(repo))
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
    out: dict[str, list[float]] = {
        k: []
        for k in (
            "set_mode wire",
            "set_mode reply",
            "hold_depth wire",
            "hold_depth reply",
            "move wire",
        )
    }
    try:
        wait_for(lambda: peer.frames("HEARTBEAT"), 20, what="the service on the link")
        time.sleep(1.5)  # connected, streams asked
        for i in range(n):
            mode, number = (("STABILIZE", 0), ("MANUAL", 19))[i % 2]
            t0 = time.monotonic()
            bus.request(topic("vehicle/cmd/set_mode"), SetModeRequest(mode=mode), timeout=5.0)
            out["set_mode reply"].append(time.monotonic() - t0)
            out["set_mode wire"].append(
                _first_frame_after(
                    peer, "COMMAND_LONG", t0, lambda m, c=number: m.command == 176 and m.param2 == c
                )
                - t0
            )
        bus.request(topic("vehicle/cmd/set_mode"), SetModeRequest(mode="ALT_HOLD"), timeout=5.0)
        for i in range(n):
            depth = 1.0 + (i % 40) * 0.1
            t0 = time.monotonic()
            bus.request(
                topic("vehicle/cmd/hold_depth"), HoldDepthRequest(depth_m=depth), timeout=5.0
            )
            out["hold_depth reply"].append(time.monotonic() - t0)
            out["hold_depth wire"].append(
                _first_frame_after(
                    peer,
                    "SET_POSITION_TARGET_GLOBAL_INT",
                    t0,
                    lambda m, d=depth: abs(m.alt + d) < 1e-4,
                )
                - t0
            )
        for i in range(max(n // 5, 20)):
            x = 100 + (i % 50) * 10
            time.sleep(random.uniform(0.0, 0.04))  # requests come at any phase of the tick
            t0 = time.monotonic()
            th = threading.Thread(
                target=bus.request,
                args=(topic("vehicle/cmd/move"), MoveRequest(x=x, duration_s=0.05)),
                kwargs={"timeout": 5.0},
            )
            th.start()
            out["move wire"].append(
                _first_frame_after(peer, "MANUAL_CONTROL", t0, lambda m, v=x: m.x == v) - t0
            )
            th.join()
    finally:
        bus.close()
        stop(proc)
        peer.close()
        router.close()
    return out


def _p50_p99(samples: list[float]) -> tuple[float, float]:
    s = sorted(samples)
    return statistics.median(s), s[min(len(s) - 1, round(0.99 * (len(s) - 1)))]


def main() -> None:
    figures = {
        "physics alone, 50 Hz": physics_rtf(),
        "physics alone, 100 Hz": physics_rtf(rate_hz=100.0),
        "whole vehicle (physics + sensors + ArduSub), 50 Hz": simulator_rtf(),
        "whole vehicle, 100 Hz": simulator_rtf(rate_hz=100.0),
        "whole vehicle + MAVLink telemetry, 50 Hz": simulator_with_telemetry_rtf(),
    }
    print(f"sim/vehicle real-time factor, headless, per CPU second (target >= {TARGET_RTF:.0f}x)")
    for name, rtf in figures.items():
        print(f"  {name:55s} {rtf:8.0f}x  ({rtf / TARGET_RTF:4.2f} of target)")
    latency = command_latency()
    print("vehicle service command latency, wall clock (service process <-> UDP peer)")
    for name, samples in latency.items():
        p50, p99 = _p50_p99(samples)
        print(
            f"  {name:30s} p50 {p50 * 1e3:7.2f} ms   p99 {p99 * 1e3:7.2f} ms   (n={len(samples)})"
        )
    ratio = statistics.median(latency["set_mode reply"]) / statistics.median(
        latency["set_mode wire"]
    )
    print(f"  set_mode reply / wire (median)  {ratio:.2f}")


if __name__ == "__main__":
    main()
