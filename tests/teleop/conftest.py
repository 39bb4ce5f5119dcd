"""Fixtures of the teleop tests: real teleop processes with a simulated gamepad inside SDL, a
recorder of what they publish, Debian's Chromium driven by Playwright, and a page station fed
by test publishers (cameras, vehicle, arm, mission)."""

from __future__ import annotations

import http.client
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import pytest

from shared.messages import CompressedImage, Time
from shared.messages.arm import ArmState
from shared.messages.mission import SequencerState
from shared.messages.teleop import LeaseState, TeleopStatus
from shared.messages.vehicle import ManualInput, VehicleTelemetry
from shared.runtime.launchfile import free_port
from shared.topics import topic
from tests.foundation.stack import spawn_component, stop, wait_for
from tests.teleop.vpad_teleop import VPAD, VPadCommand

MANUAL = topic("vehicle/manual")
LEASE = topic("teleop/lease")
STATUS = topic("teleop/{station}/status")


class Recorder:
    """Everything teleop publishes, stamped with the monotonic time it arrived."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.lock = threading.Lock()
        self.manual: list[tuple[float, ManualInput]] = []
        self.lease: list[tuple[float, LeaseState]] = []
        self.status: dict[str, TeleopStatus] = {}
        bus.subscribe(MANUAL, lambda m: self._add(self.manual, m))
        bus.subscribe(LEASE, lambda m: self._add(self.lease, m))
        bus.subscribe(STATUS, lambda m: self.status.__setitem__(m.station, m))

    def _add(self, into: list, msg: Any) -> None:
        with self.lock:
            into.append((time.monotonic(), msg))

    def manual_since(self, t: float, source: str | None = None) -> list[tuple[float, ManualInput]]:
        with self.lock:
            return [
                (ts, m)
                for ts, m in self.manual
                if ts >= t and (source is None or m.source == source)
            ]

    def wait_manual(
        self,
        pred,
        since: float,
        timeout: float = 5.0,
        source: str | None = None,
        what: str = "manual input",
    ):
        def check():
            for ts, m in self.manual_since(since, source):
                if pred(m):
                    return ts, m
            return None

        return wait_for(check, timeout, what=what)

    def holder(self) -> str | None:
        with self.lock:
            return self.lease[-1][1].holder if self.lease else None

    def wait_status(self, station: str, pred, timeout: float = 5.0, what: str = "status"):
        return wait_for(
            lambda: (s := self.status.get(station)) is not None and pred(s) and s,
            timeout,
            what=what,
        )


class Station:
    """One teleop process with its virtual pad."""

    def __init__(self, proc, bus, station: str, port: int) -> None:
        self.proc, self.bus, self.station, self.port = proc, bus, station, port

    def pad(self, action: str = "set", **kw: Any) -> float:
        """Drive the virtual pad; returns when the pad took it (CLOCK_MONOTONIC, which the
        processes of this machine share)."""
        reply = self.bus.request(
            VPAD, VPadCommand(action=action, **kw), timeout=5.0, station=self.station
        )
        return float(reply.detail)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"


@pytest.fixture
def recorder(bus_factory) -> Recorder:
    return Recorder(bus_factory("recorder"))


@pytest.fixture
def stations(router, child_env, bus_factory) -> Iterator[Any]:
    """``start(station, **config)`` runs a teleop process with a virtual pad attached."""
    bus = bus_factory("pad-driver")
    started: list[Station] = []

    def start(station: str, wait_ready: bool = True, **config: Any) -> Station:
        port = config.pop("http_port", free_port())
        cfg = {"station": station, "http_port": port, "lease_timeout_s": 1.0, **config}
        proc = spawn_component(
            "tests.teleop.vpad_teleop", f"teleop-{station}", router, child_env, cfg
        )
        s = Station(proc, bus, station, port)
        started.append(s)
        if wait_ready:
            wait_for(
                lambda: _answers(bus, station), 20.0, interval=0.1, what=f"teleop {station} up"
            )
        return s

    yield start
    for s in started:
        out = stop(s.proc)
        if s.proc.returncode not in (0, -9, -15):
            print(f"--- teleop {s.station} (exit {s.proc.returncode}) ---\n{out}")


def _answers(bus, station: str) -> bool:
    try:
        bus.request(VPAD, VPadCommand(action="set"), timeout=0.5, station=station)
        return True
    except Exception:
        return False


@dataclass(frozen=True)
class NoBrowser:
    """Why the page test cannot run, and whether that fails the run (under CI) or skips it."""

    reason: str
    fatal: bool


def browser_or_reason(
    env: Mapping[str, str], which: Callable[[str], str | None]
) -> str | NoBrowser:
    """Debian's Chromium on ``PATH``, or why not. Outside CI a machine without it skips the page
    test; under CI (``CI`` set, and not false/0/no) it fails the run: CI installs the browser
    (.ci/run), so it cannot go green without the page test."""
    path = which("chromium")
    if path:
        return path
    ci = env.get("CI", "").strip().lower() not in ("", "0", "false", "no", "off")
    if ci:
        return NoBrowser(
            f"CI={env['CI']} but no Chromium on PATH: CI must run the page test "
            "(apt-get install chromium, as .ci/run does)",
            fatal=True,
        )
    return NoBrowser("needs Chromium: apt-get install chromium (Debian's)", fatal=False)


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    """Headless Chromium (Debian's, as CI installs it: apt-get install chromium). Per module:
    Playwright's sync API keeps an asyncio loop running in the main thread while it is open,
    and a later test's asyncio.run() in the same process would refuse to start."""
    found = browser_or_reason(os.environ, shutil.which)
    if isinstance(found, NoBrowser):
        if found.fatal:
            pytest.fail(found.reason, pytrace=False)
        pytest.skip(found.reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=found, headless=True, args=["--no-sandbox"])
        try:
            yield browser
        finally:
            browser.close()


IMAGE = topic("camera/{camera}/image")


def jpeg(width: int, height: int, shade: int) -> bytes:
    img = np.full((height, width, 3), shade, np.uint8)
    cv2.putText(
        img, str(shade), (10, height // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2
    )
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


class Publishers:
    """Cameras at 10 Hz and the vehicle, arm and mission at 10 Hz, until stopped."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.depth_m = 1.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.frames = {"side": jpeg(320, 240, 60), "top": jpeg(160, 120, 120)}

    def start(self) -> Publishers:
        self._thread.start()
        return self

    def _run(self) -> None:
        n = 0
        while not self._stop.is_set():
            n += 1
            stamp = time.time_ns()
            for cam, data in self.frames.items():
                msg = CompressedImage(
                    timestamp=Time.from_ns(stamp),
                    frame_id=f"camera_{cam}",
                    data=data,
                    format="jpeg",
                    sequence=n,
                )
                self.bus.publish(IMAGE, msg, camera=cam)
            self.depth_m += 0.01
            self.bus.publish(
                topic("vehicle/telemetry"),
                VehicleTelemetry(
                    stamp_ns=stamp,
                    link="connected",
                    armed=True,
                    mode="ALT_HOLD",
                    depth_m=self.depth_m,
                    heading_rad=1.0,
                    altitude_valid=True,
                    altitude_m=0.8,
                ),
            )
            self.bus.publish(
                topic("manipulator/state"),
                ArmState(
                    stamp_ns=stamp,
                    motion="holding",
                    link="connected",
                    tip_estimate_m=[0.01, 0.02, -0.28],
                    measured_pa=[41000.0, 42000.0, 43000.0, 20000.0, 60000.0],
                    gripper="closed",
                ),
            )
            self.bus.publish(
                topic("sequencer/state"),
                SequencerState(
                    stamp_ns=stamp, state="search", mission="missions/demo.py", detail="leg 2 of 4"
                ),
            )
            time.sleep(0.1)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


@pytest.fixture
def page_station(router, child_env, bus_factory):
    port = free_port()
    proc = spawn_component(
        "services.teleop",
        "teleop-page",
        router,
        child_env,
        {"station": "page", "input": "none", "http_port": port, "lease_timeout_s": 0.5},
    )
    pubs = Publishers(bus_factory("publishers")).start()

    def up() -> bool:
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=1)
            c.request("GET", "/api/state")
            return c.getresponse().status == 200
        except OSError:
            return False

    wait_for(up, 20.0, interval=0.1, what="the page server")
    yield port, pubs
    pubs.stop()
    stop(proc)
