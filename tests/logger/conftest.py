"""Fixtures of the logger tests: a real logger process on the test router, and its status."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from shared.bus import Bus, ZenohSettings
from shared.messages import Health, LoggerStatus
from shared.runtime.launchfile import free_port
from shared.topics import HEALTH, topic
from tests.foundation.stack import REPO, spawn_component, stop, wait_for
from tests.logger.dive import DivePublisher

STATUS = topic("logger/status")
SEAPICK = [sys.executable, "-m", "shared.cli"]
DIVE_S = 4.0
FOXGLOVE_SCHEMAS = REPO / "tests" / "data" / "foxglove-schemas"


class StatusWatch:
    """The newest logger/status (and every one seen) from a real subscription."""

    def __init__(self, bus: Bus) -> None:
        self.latest: LoggerStatus | None = None
        self.seen: list[LoggerStatus] = []
        self._lock = threading.Lock()
        bus.subscribe(STATUS, self._on)

    def _on(self, msg: LoggerStatus) -> None:
        with self._lock:
            self.latest = msg
            self.seen.append(msg)

    def wait(self, predicate, timeout: float = 15.0, what: str = "logger status") -> LoggerStatus:
        return wait_for(
            lambda: self.latest if self.latest and predicate(self.latest) else None,
            timeout,
            what=what,
        )


class LoggerProc:
    def __init__(self, router: str, env: dict, directory: Path, **config) -> None:
        self.directory = directory
        self.proc = spawn_component(
            "services.logger", "logger", router, env, {"directory": str(directory), **config}
        )
        self.output = ""

    def stop(self) -> str:
        self.output += stop(self.proc, timeout=8.0)
        return self.output

    def kill9(self) -> None:
        self.proc.kill()
        self.proc.wait(5)


@pytest.fixture
def logger_factory(router, child_env, tmp_path):
    made: list[LoggerProc] = []

    def make(directory: Path | None = None, **config) -> LoggerProc:
        lp = LoggerProc(router, child_env, directory or tmp_path / "logs", **config)
        made.append(lp)
        return lp

    yield make
    for lp in made:
        if lp.proc.poll() is None:
            lp.stop()


def seapick(
    *args: str, env: dict | None = None, timeout: float = 120.0
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SEAPICK, *args], capture_output=True, text=True, env=env, cwd=REPO, timeout=timeout
    )


def log_info(*paths: Path | str, validate: bool = False) -> dict:
    out = seapick("log", "info", "--json", *(["--validate"] if validate else []), *map(str, paths))
    assert out.returncode == 0, out.stderr + out.stdout
    return json.loads(out.stdout)


def dive_folders(directory: Path) -> list[Path]:
    return sorted(p for p in directory.iterdir() if p.is_dir())


def foxglove_schema(name: str) -> dict:
    return json.loads((FOXGLOVE_SCHEMAS / f"{name}.json").read_text())


def settle(seconds: float = 0.3) -> None:
    time.sleep(seconds)


@pytest.fixture(scope="session")
def logged_dive(tmp_path_factory):
    """One dive, recorded once for the whole session: a real logger process records a real
    pinger process and every domain's message types published at their rates for 4 s."""
    tmp = tmp_path_factory.mktemp("dive")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    env = dict(os.environ, SEAPICK_ZENOH_CONNECT=endpoint, PYTHONPATH=str(REPO))
    launch = tmp / "dive.toml"
    launch.write_text('[launch]\nvehicle = "rov1"\n# the launch file of this dive\n')
    notes = tmp / "notes.txt"
    notes.write_text("trial 7, bay 2\n")
    bus = Bus.open("rov1", "testpub", ZenohSettings(connect=(endpoint,)))
    healths: list[Health] = []
    bus.subscribe(HEALTH, healths.append, service="logger")
    watch = StatusWatch(bus)
    logger = LoggerProc(
        endpoint, env, tmp / "logs", launch_file=str(launch), attach=[str(notes)], pre_roll_s=0.0
    )
    pinger = None
    try:
        watch.wait(lambda s: s.recording, what="the logger recording")
        time.sleep(0.3)
        pinger = spawn_component(
            "tests.components.pinger", "pinger", endpoint, env, {"timer_hz": 50.0}
        )
        publisher = DivePublisher(bus)
        counts = publisher.run(DIVE_S)
        time.sleep(0.8)  # the last samples reach the logger
        pinger_out = stop(pinger)
        status_before_stop = watch.latest
        logger_out = logger.stop()
        assert logger.proc.returncode == 0, logger_out
    finally:
        if pinger is not None and pinger.poll() is None:
            stop(pinger)
        if logger.proc.poll() is None:
            logger.stop()
        bus.close()
        router.close()
    folders = dive_folders(tmp / "logs")
    assert len(folders) == 1, folders
    return {
        "folder": folders[0],
        "counts": counts,
        "events": publisher.events,
        "status": status_before_stop,
        "watch": watch,
        "healths": healths,
        "launch": launch,
        "notes": notes,
        "pinger_out": pinger_out,
        "logger_out": logger_out,
    }
