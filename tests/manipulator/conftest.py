"""Real parts for the manipulator tests: a Zenoh router per module, component processes (their
output in log files), and the whole simulated arm stack on the sim clock."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import zenoh

from shared.bus import Bus, ZenohSettings
from shared.bus.qos import QOS
from shared.messages import ArmGoto, ClockAck, VehicleTelemetry, encode
from shared.runtime.launchfile import free_port
from shared.runtime.lockstep import PHASE_INDEX, encode_stamp
from shared.runtime.service import Common
from shared.topics import CLOCK, CLOCK_ACK, topic

REPO = Path(__file__).resolve().parents[2]
STATE = topic("manipulator/state")
TRUTH = topic("sim/arm/truth")
PNEUMATIC = topic("sim/pneumatic/truth")
TELEMETRY = topic("vehicle/telemetry")
GOTO = topic("manipulator/cmd/goto")
SPEED = 2.0  # sim clock speed of the stack (and the demo tests)
DEPTH_SOURCE = "test-depth"  # the test's lockstep instance (it stands in for the vehicle)


def wait_for(predicate, timeout: float, what: str, interval: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def module_router():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    yield endpoint
    session.close()


class Procs:
    """Component processes started with ``python -m shared.runtime.child``."""

    def __init__(self, router: str, log_dir: Path) -> None:
        self.router, self.log_dir = router, log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(
        self,
        module: str,
        instance: str,
        config: dict | None = None,
        sim_time: bool = False,
        speed: float = 1.0,
    ) -> subprocess.Popen:
        common = Common(
            vehicle="rov1",
            zenoh=ZenohSettings(connect=(self.router,)),
            sim_time=sim_time,
            speed=speed,
        )
        spec = {
            "module": module,
            "instance": instance,
            "config": config or {},
            "common": common.to_json(),
        }
        env = dict(
            os.environ,
            SEAPICK_ZENOH_CONNECT=self.router,
            SEAPICK_SIM_SPEED=repr(speed),
            PYTHONPATH=str(REPO),
        )
        log = open(self.log_dir / f"{instance}.log", "ab")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen(
            [sys.executable, "-m", "shared.runtime.child", json.dumps(spec)],
            env=env,
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        proc.log = log  # type: ignore[attr-defined]
        self.procs[instance] = proc
        return proc

    def kill(self, instance: str, sig: int = signal.SIGKILL) -> None:
        proc = self.procs.pop(instance)
        if proc.poll() is None:
            proc.send_signal(sig)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        proc.log.close()  # type: ignore[attr-defined]

    def log(self, instance: str) -> str:
        path = self.log_dir / f"{instance}.log"
        return path.read_text(errors="replace")[-3000:] if path.exists() else ""

    def stop_all(self) -> None:
        for name in reversed(list(self.procs)):
            self.kill(name, signal.SIGTERM)


class Stack:
    """sim.clock, sim.pneumatic, sim.arm and the manipulator; the test stands in for the
    vehicle (it publishes vehicle/telemetry at ``depth``)."""

    def __init__(self, router: str, tmp: Path) -> None:
        self.port = str(tmp / "pneumatic")
        self.procs = Procs(router, tmp)
        self.bus = Bus.open("rov1", "test", ZenohSettings(connect=(router,)))
        self.states: deque = deque(maxlen=5000)
        self.truths: deque = deque(maxlen=5000)
        self.pneumatic: deque = deque(maxlen=5000)
        self.sim_ns = 0
        self.depth = 0.0
        self.depth_rate = 0.0  # m/s of sim time, positive descending (as the vehicle reports)
        self._ramp: tuple[float, float, float, float] | None = None  # from, t0_s, rate, to
        self.publishing = threading.Event()
        self.publishing.set()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        # in lockstep the test's depth is a participant of the service phase, as the vehicle
        # service is: the depth for tick k goes out in step k, so the arm sees the depth of sim
        # time whatever the load (a wall-timed publisher starved beside busy loops made it jump)
        self._lockstep, self._acked = False, -1
        self._token = self.bus.session.liveliness().declare_token(
            f"seapick/rov1/@lockstep/service/{DEPTH_SOURCE}"
        )
        qos = QOS["lockstep"]
        self._depth_pub, self._ack_pub = (
            self.bus.session.declare_publisher(
                self.bus.key(t), congestion_control=qos.congestion_control, priority=qos.priority
            )
            for t in (TELEMETRY, CLOCK_ACK)
        )
        self.bus.subscribe(STATE, self.states.append)
        self.bus.subscribe(TRUTH, self.truths.append)
        self.bus.subscribe(PNEUMATIC, self.pneumatic.append)
        self.bus.subscribe(CLOCK, self._on_clock)
        threading.Thread(target=self._publish_depth, daemon=True).start()

    def _telemetry(self, t_s: float) -> VehicleTelemetry:
        with self._lock:
            if self._ramp is not None:
                start, t0, rate, to = self._ramp
                sign = 1.0 if to > start else -1.0
                d = start + sign * rate * (t_s - t0)
                self.depth = to if (d - to) * sign >= 0 else d
                self.depth_rate = 0.0 if self.depth == to else sign * rate
            return VehicleTelemetry(
                depth_m=self.depth, link="connected", depth_rate_m_s=self.depth_rate
            )

    def _on_clock(self, msg) -> None:  # Zenoh's thread
        self.sim_ns = msg.stamp_ns
        if not msg.lockstep or msg.phase != "service" or msg.only not in ("", DEPTH_SOURCE):
            return
        self._lockstep = True
        if msg.tick > self._acked:
            if self.publishing.is_set():
                stamp = encode_stamp(msg.tick, PHASE_INDEX["service"], DEPTH_SOURCE)
                self._depth_pub.put(encode(self._telemetry(msg.stamp_ns / 1e9)), attachment=stamp)
            self._acked = msg.tick
        ack = ClockAck(
            stamp_ns=msg.stamp_ns, instance=DEPTH_SOURCE, tick=self._acked, phase="service"
        )
        self._ack_pub.put(encode(ack))

    def _publish_depth(self) -> None:  # a clock that is not lockstep: at 100 Hz of wall time
        while not self._stop.wait(0.01):
            if self.publishing.is_set() and not self._lockstep:
                self.bus.publish(TELEMETRY, self._telemetry(self.sim_s))

    @property
    def sim_s(self) -> float:
        return self.sim_ns / 1e9

    def start(self) -> None:
        # lockstep at the arm's 50 Hz control rate: a loaded machine slows the run down, never
        # the arm alone
        clock = {"lockstep": True, "tick_s": 0.02}
        self.procs.start("sim.clock", "sim.clock", clock, sim_time=True, speed=SPEED)
        self.procs.start("sim.pneumatic", "sim.pneumatic", {"port": self.port}, True, SPEED)
        self.procs.start("sim.arm", "sim.arm", {}, True, SPEED)
        self.start_manipulator()

    def start_manipulator(self) -> None:
        self.procs.start("services.manipulator", "manipulator", {"port": self.port}, True, SPEED)
        self.wait_state(
            lambda s: s.link == "connected" and s.motion_allowed,
            30,
            "the manipulator connected to the simulated driver",
        )

    def wait_state(self, pred, timeout: float, what: str):
        try:
            return wait_for(
                lambda: self.states and pred(self.states[-1]) and self.states[-1], timeout, what
            )
        except AssertionError:
            raise AssertionError(
                f"{what}: last state {self.states[-1] if self.states else None}\n"
                f"{self.procs.log('manipulator')}"
            ) from None

    def request(self, t, msg, timeout: float = 10.0):
        return self.bus.request(t, msg, timeout=timeout)

    def goto(self, point, speed: float = 0.06, wait: bool = True):
        return self.request(GOTO, ArmGoto(point_m=list(point), speed_m_s=speed, wait=wait), 20.0)

    def set_depth(self, depth: float) -> None:
        with self._lock:
            self._ramp, self.depth, self.depth_rate = None, depth, 0.0
        # level: the tip's depth, 0.15 m (the mount) + its setpoint's z below the vehicle
        self.wait_state(
            lambda s: abs(s.depth_m - (depth + 0.15 - s.setpoint_m[2])) < 1e-6,
            5,
            f"depth {depth} m",
        )

    def ramp_depth(self, to: float, rate_m_s: float = 1.0) -> None:
        """Change the published depth at ``rate_m_s`` of sim time; returns once it is ``to``."""
        with self._lock:
            self._ramp = (self.depth, self.sim_s, rate_m_s, to)
        wait_for(lambda: self.depth == to, 120, f"the depth ramp to {to} m")
        with self._lock:
            self._ramp = None

    def next_truths(self, n: int, timeout: float = 10.0) -> list:
        mark = self.truths[-1].stamp_ns if self.truths else 0

        def newer():
            got = [t for t in list(self.truths) if t.stamp_ns > mark]
            return got[:n] if len(got) >= n else None

        return wait_for(newer, timeout, f"{n} arm truth samples")

    def settled_tip(self, n: int = 10, tolerance_m: float = 0.3e-3, timeout: float = 20.0):
        """The mean tip over ``n`` samples once two successive means agree within
        ``tolerance_m``: "at_target" means the setpoints arrived, and the valves, PID and a
        starved process (at load) can take a moment longer to bring the arm there."""
        deadline = time.monotonic() + timeout
        last = np.mean([t.tip_m for t in self.next_truths(n)], axis=0)
        while True:
            tip = np.mean([t.tip_m for t in self.next_truths(n)], axis=0)
            if np.linalg.norm(tip - last) < tolerance_m:
                return tip
            if time.monotonic() > deadline:
                raise AssertionError(f"the tip did not settle in {timeout} s: {last} -> {tip}")
            last = tip

    def close(self) -> None:
        self._stop.set()
        self._token.undeclare()
        self.procs.stop_all()
        self.bus.close()


@pytest.fixture(scope="module")
def stack(module_router, tmp_path_factory):
    s = Stack(module_router, tmp_path_factory.mktemp("manipulator"))
    try:
        s.start()
        yield s
    finally:
        s.close()
