"""The simulated stack for mission tests: every part of deploy/sim.toml but the sequencer (and
the side camera and logger, to keep the tests light) as real processes on a private network,
on a small world with its animals near the dive start; a sequencer process per test runs that
test's mission against it. An observer records what the sequencer says."""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from services.sequencer.dive_cli import prepare
from shared.bus import Bus, ZenohSettings
from shared.runtime.launcher import Launcher
from shared.runtime.service import Common
from shared.topics import topic
from sim.world import generate

REPO = Path(__file__).resolve().parents[2]
SPEED = 10.0
WORLD = dict(
    world_seed=4,
    patch_size_m=4.0,
    sea_cucumbers=2,
    urchins=2,
    scallops=2,
    near_start=6,
    start_radius_m=1.0,
    stones_per_m2=0.5,
)
LEAVE_OUT = ("sim.camera_side", "camera_side", "logger", "sequencer")


class SimStack:
    def __init__(self, log_dir: str, overrides: dict[str, dict] | None = None) -> None:
        """``overrides``: config values per instance (e.g. ``{"sim.arm": {...}}``)."""
        args = argparse.Namespace(
            launch=str(REPO / "deploy" / "sim.toml"),
            mission=None,
            seed=None,
            current=None,
            depth=None,
            speed=SPEED,
        )
        spec = prepare(args)
        spec.entries = [e for e in spec.entries if e.instance not in LEAVE_OUT]
        for e in spec.entries:
            e.config.update({k: v for k, v in WORLD.items() if k in e.config})
            e.config.update((overrides or {}).get(e.instance, {}))
        self.world = generate(WORLD)
        self.launcher = Launcher(spec, log_dir=log_dir)
        self.log_dir = log_dir
        self.endpoint = spec.zenoh.listen[0]
        self._stop = threading.Event()

    def start(self) -> None:
        self.launcher.open_network()
        self.launcher.start()
        self._poller = threading.Thread(target=self._poll, daemon=True)
        self._poller.start()

    def _poll(self) -> None:
        while not self._stop.is_set():
            self.launcher.poll()
            time.sleep(0.1)

    def stop(self) -> None:
        self._stop.set()
        self.launcher.stop()

    def bus(self, name: str) -> Bus:
        return Bus.open("rov1", name, ZenohSettings(connect=(self.endpoint,)))

    def sequencer(self, mission: Path, **config) -> subprocess.Popen:
        """A sequencer process running ``mission`` on this stack."""
        common = Common(
            vehicle="rov1",
            zenoh=ZenohSettings(connect=(self.endpoint,)),
            sim_time=True,
            speed=SPEED,
        )
        spec = {
            "module": "services.sequencer",
            "instance": "sequencer",
            "config": {"mission": str(mission), **config},
            "common": common.to_json(),
        }
        env = dict(
            os.environ,
            SEAPICK_SIM_SPEED=repr(SPEED),
            PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
        )
        log = open(os.path.join(self.log_dir, f"sequencer-{mission.stem}.log"), "ab")  # noqa: SIM115
        return subprocess.Popen(
            [sys.executable, "-m", "shared.runtime.child", json.dumps(spec)],
            env=env,
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
        )

    def animal_near(self, north_m: float, east_m: float, species: str | None = None):
        cands = [a for a in self.world.animals if species is None or a.species == species]
        return min(cands, key=lambda a: math.hypot(a.north_m - north_m, a.east_m - east_m))


@dataclass
class Observer:
    """Everything the sequencer, the vehicle and the arm say, with callbacks on events (run on
    a thread of their own: they may send requests, which must not wait on Zenoh's thread)."""

    bus: Bus
    events: list = field(default_factory=list)
    world: list = field(default_factory=list)  # sim/world/event: what really happened
    states: list = field(default_factory=list)
    summary: object = None
    telemetry: object = None
    arm: object = None
    on_event: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self._queue: queue.Queue = queue.Queue()
        self.errors: list[BaseException] = []
        threading.Thread(target=self._run_hooks, daemon=True).start()
        self.bus.subscribe(topic("sequencer/event"), self._event)
        self.bus.subscribe(topic("sequencer/state"), self.states.append)
        self.bus.subscribe(topic("sequencer/summary"), self._summary)
        self.bus.subscribe(topic("sim/world/event"), self.world.append)
        self.bus.subscribe(topic("vehicle/telemetry"), lambda m: setattr(self, "telemetry", m))
        self.bus.subscribe(topic("manipulator/state"), lambda m: setattr(self, "arm", m))

    def _event(self, e) -> None:
        self.events.append(e)
        self._queue.put(e)

    def _run_hooks(self) -> None:
        while True:
            e = self._queue.get()
            for hook in list(self.on_event):
                try:
                    hook(e)
                except BaseException as exc:  # reported by the test (check_hooks)
                    self.errors.append(exc)

    def check_hooks(self) -> None:
        if self.errors:
            raise self.errors[0]

    def _summary(self, s) -> None:
        if self.summary is None:
            self.summary = s

    def kinds(self, kind: str, **match) -> list:
        return [
            e
            for e in self.events
            if e.kind == kind and all(getattr(e, k) == v for k, v in match.items())
        ]

    def wait(self, predicate, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.05)
        tail = "; ".join(f"{e.kind}: {e.detail}" for e in self.events[-8:])
        raise AssertionError(
            f"timed out after {timeout_s:g} s waiting for {what} (last events: {tail})"
        )


def write_mission(tmp_path: Path, name: str, body: str) -> Path:
    p = tmp_path / f"{name}.py"
    p.write_text(body)
    return p
